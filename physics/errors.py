"""The one error type for bad input anywhere in poolbot: what was wrong, and what to do.

Every layer raises :class:`BadInput` for input a user can fix (a garbled file, an impossible table
state, a photo that is not a photo). The CLI turns it into exit status 2 with a one-line reason and
a hint; the server into a 4xx ``{"error", "detail", "hint"}``.
"""

from __future__ import annotations


class BadInput(ValueError):
    """Input a user can fix. ``code`` is a short machine-readable name for the HTTP API."""

    def __init__(self, detail: str, hint: str = "", code: str = "bad_input"):
        super().__init__(detail)
        self.detail = detail
        self.hint = hint
        self.code = code

    def to_json(self) -> dict:
        return {"error": self.code, "detail": self.detail, "hint": self.hint}
