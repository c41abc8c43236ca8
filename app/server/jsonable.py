"""The server's JSON responses: :func:`physics.jsonable.plain` applied to every answer."""

from __future__ import annotations

from typing import Any

from physics.jsonable import plain

__all__ = ["plain", "plain_response_class"]


def plain_response_class():
    """The server's default response: JSON made by :func:`plain`, so a route's answer holding
    NaN (a pocketed ball's centre) or numpy values is ``null`` and numbers, never a 500."""
    import json

    from fastapi.responses import JSONResponse

    class PlainJSONResponse(JSONResponse):
        def render(self, content: Any) -> bytes:
            return json.dumps(plain(content), ensure_ascii=False, allow_nan=False,
                              separators=(",", ":")).encode("utf-8")

    return PlainJSONResponse
