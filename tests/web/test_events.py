"""The live event stream over a real HTTP connection: ``hello`` with the status first, then
events as they happen; a camera page's stream counts as the camera link."""

from __future__ import annotations

import json
import time

import httpx

STREAM_WAIT = 10.0  # s


LIVE_EVENTS_BEFORE = 20  # other live events the stream may carry before the one published


def next_event(lines):
    """The next event of a stream's line iterator (one iterator per stream: a closed
    iterator closes the connection)."""
    for line in lines:
        if line.startswith("data: "):
            return json.loads(line[6:])
    return None


def test_stream_starts_with_hello_then_live_events(live_server):
    base, services = live_server(camera="phone")
    with httpx.Client(timeout=STREAM_WAIT) as client:
        with client.stream("GET", f"{base}/api/events") as response:
            assert response.headers["content-type"].startswith("text/event-stream")
            lines = response.iter_lines()
            first = next_event(lines)
            assert first["type"] == "hello"
            assert first["status"]["links"]["mcu"]["connected"] is True
            services.hub.publish("error", stage="test", error="x", detail="d", hint="h")
            # the live link's own reports (e.g. the board's protocol hello) may come first
            event = next_event(lines)
            for _ in range(LIVE_EVENTS_BEFORE):
                if event is None or event["type"] == "error":
                    break
                event = next_event(lines)
            assert event["type"] == "error" and event["hint"] == "h"


def test_camera_page_stream_is_the_camera_link(live_server):
    base, services = live_server(camera="phone")
    assert services.camera.status()["connected"] is False
    with httpx.Client(timeout=STREAM_WAIT) as client:
        with client.stream("GET", f"{base}/api/events?role=camera") as response:
            lines = response.iter_lines()
            hello = next_event(lines)
            assert hello["role"] == "camera"
            deadline = time.monotonic() + STREAM_WAIT
            while not services.camera.status()["connected"]:
                assert time.monotonic() < deadline
                time.sleep(0.05)
            status = client.get(f"{base}/api/status").json()
            assert status["links"]["camera"]["pages"] == 1
