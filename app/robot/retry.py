"""What a hop of the pipeline raises when the far end does not answer in time.

A :class:`LinkTimeout` is not the user's input at fault (that is ``BadInput``) but a link that
stayed silent through every attempt: the µC serial port or the camera. The pipeline turns it into
an ``error`` event with the hint, shown on the dashboard.
"""

from __future__ import annotations


class LinkTimeout(RuntimeError):
    def __init__(self, link: str, detail: str, hint: str = ""):
        super().__init__(detail)
        self.link = link
        self.detail = detail
        self.hint = hint

    def to_json(self) -> dict:
        return {"error": f"{self.link}_timeout", "detail": self.detail, "hint": self.hint}
