"""How a hop to the far end is retried, and what it raises when the far end stays silent.

Both links of the robot ask and wait: the µC bridge sends a shot frame and waits for the receipt,
the camera hub sends a capture request and waits for a photo. :func:`until_answered` is their one
retry rule: up to ``attempts`` tries, a ``link``/``retry`` event on the hub after each silent one
(with the reason the try gives as :class:`NoAnswer`), and a :class:`LinkTimeout` after the last.

A :class:`LinkTimeout` is not the user's input at fault (that is ``BadInput``) but a link that
stayed silent through every attempt. The pipeline turns it into an ``error`` event with the hint,
shown on the dashboard.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:  # the hub's type only: the robot's parts do not import the server
    from app.server.events import EventHub

T = TypeVar("T")


class LinkTimeout(RuntimeError):
    def __init__(self, link: str, detail: str, hint: str = ""):
        super().__init__(detail)
        self.link = link
        self.detail = detail
        self.hint = hint

    def to_json(self) -> dict:
        return {"error": f"{self.link}_timeout", "detail": self.detail, "hint": self.hint}


class NoAnswer(Exception):
    """One attempt that got no answer; its message says why (the retry event's ``detail``)."""


def until_answered(
    hub: EventHub,
    link: str,
    attempts: int,
    attempt: Callable[[int], T],
    detail: str,
    hint: str,
) -> tuple[T, int]:
    """``(answer, attempts it took)`` from ``attempt(n)``, ``n = 1 … attempts``.

    ``attempt`` returns the answer or raises :class:`NoAnswer`; each silent attempt publishes
    ``link`` state ``retry`` on ``hub``. After the last one, ``LinkTimeout(link, detail, hint)``
    is raised."""
    for n in range(1, attempts + 1):
        try:
            return attempt(n), n
        except NoAnswer as exc:
            hub.publish("link", link=link, state="retry", attempt=n, detail=str(exc))
    raise LinkTimeout(link, detail, hint)
