"""Security by default and admission control over HTTP (issue 15): the token on every route off
loopback, no path in any answer, hostile Origin and Host refused on loopback too, hostile bodies
answered 400, bounded plans with 429 + Retry-After, controls answered while plans wait."""

from __future__ import annotations

import errno
import struct
import threading
import zlib

import numpy as np
import pytest

from app.server.storage import FaultyDisk

WAIT = 30.0  # s: liveness bound (a control stuck behind plans would never answer)
LOCAL = "127.0.0.1:8000"
SPARSE = [[0.5, 0.46], [1.2, 0.5]] + [None] * 14


def png_header(width: int, height: int) -> bytes:
    """A PNG that claims ``width`` × ``height`` pixels (a decompression bomb's header)."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk
            + struct.pack(">I", zlib.crc32(chunk)) + b"\0" * 64)


def test_off_loopback_every_api_route_needs_the_token(client_factory, tmp_path):
    client, services = client_factory(host="0.0.0.0", camera="phone")
    token = services.settings.token
    assert token
    for path in ("/api/status", "/api/events", "/api/photo/0001-api-photo.jpg"):
        r = client.get(path)
        assert r.status_code == 401, path
        assert r.json()["error"] == "unauthorized" and r.json()["hint"]
    assert client.get("/api/status", headers={"x-poolbot-token": "wrong"}).status_code == 401
    r = client.get("/api/status", headers={"authorization": f"Bearer {token}"})
    assert r.status_code == 200
    assert "HttpOnly" in r.headers["set-cookie"] and "SameSite=Strict" in r.headers["set-cookie"]
    # The cookie is what lets <img src> and EventSource carry the token.
    assert client.get("/api/status").status_code == 200
    client.cookies.clear()
    assert client.get(f"/api/status?token={token}").status_code == 200
    assert client.get("/").status_code == 200, "the pages ask for the token; they hold no data"


def test_no_answer_shows_a_path(client_factory, tmp_path):
    client, services = client_factory(camera="phone")
    status = client.get("/api/status")
    assert status.json()["run"] == services.store.root.name
    assert str(tmp_path) not in status.text and "run_folder" not in status.json()
    r = client.get("/api/photo/" + "a" * 5000)
    assert r.status_code == 400 and str(tmp_path) not in r.text and len(r.text) < 500


@pytest.mark.parametrize("headers", [
    {"origin": "http://evil.example"},
    {"origin": "null"},
    {"origin": "http://127.0.0.1:9999"},  # another local server's page
    {"sec-fetch-site": "cross-site"},
    {"host": "evil.example:8000", "origin": "http://evil.example:8000"},  # DNS rebinding
])
def test_no_web_page_can_drive_the_robot_even_on_loopback(client_factory, headers):
    client, services = client_factory()
    pressed = []
    services.robot.press = pressed.append
    r = client.post("/api/robot/move", headers={"host": LOCAL, **headers})
    assert r.status_code == 403 and r.json()["error"] == "forbidden_origin" and r.json()["hint"]
    assert pressed == []


def test_the_dashboards_own_requests_pass(client_factory):
    client, services = client_factory()
    pressed = []
    services.robot.press = pressed.append
    same = {"host": LOCAL, "origin": f"http://{LOCAL}", "sec-fetch-site": "same-origin"}
    assert client.post("/api/robot/move", headers=same).status_code == 200
    assert client.post("/api/robot/move").status_code == 200, "curl sends no Origin"
    assert pressed == ["move", "move"]


@pytest.mark.parametrize("body", [
    b"[" * 50_000 + b"]" * 50_000,
    b'{"balls": ' + b"[" * 1000 + b"]" * 1000 + b"}",
    b'{"balls": [[' + b"1" * 4301 + b', 0.5]]}',
    b'{"balls": [[1e' + b"9" * 500 + b', 0.5]]}',
])
def test_hostile_json_is_a_400_not_a_500(client_factory, body):
    client, _ = client_factory(camera="phone")
    r = client.post("/api/plan", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 400, r.text
    assert r.json()["hint"]


def test_a_pixel_bomb_is_refused_before_decoding_and_not_kept(client_factory):
    client, services = client_factory(camera="phone")
    r = client.post("/api/detect", content=png_header(20_000, 20_000),
                    headers={"content-type": "image/png"})
    assert r.status_code == 415 and "too large" in r.json()["detail"]
    r = client.post("/api/detect", content=b"\0" * 10_000,
                    headers={"content-type": "application/octet-stream"})
    assert r.status_code == 415
    assert not list(services.store.root.glob("*-photo*")), "refused photos are not kept"


def test_a_read_only_run_folder_still_answers_plan_and_detect(test_params, tmp_path):
    from fastapi.testclient import TestClient

    from app.server.app import create_app
    from app.server.services import Services
    from app.server.settings import make_settings

    disk = FaultyDisk(errno.EROFS)
    settings = make_settings(data_dir=tmp_path / "ro", params=test_params, warm_planner=False,
                             seed=1)
    services = Services.start(settings, disk)
    try:
        with TestClient(create_app(services=services)) as client:
            photo = services.robot.photo()
            r = client.post("/api/detect", content=photo, headers={"content-type": "image/jpeg"})
            assert r.status_code == 200, r.text
            assert any(w.startswith("not stored: the run folder is read-only")
                       for w in r.json()["warnings"])
            r = client.post("/api/plan", json={"balls": SPARSE})
            assert r.status_code == 200, r.text
            assert r.json()["shot"] is not None and r.json()["warnings"]
            status = client.get("/api/status").json()
            assert status["storage"]["state"] == "read_only"
            assert any(e["stage"] == "storage" for e in status["errors"])
    finally:
        services.close()


def test_plans_queue_in_bounds_and_controls_come_first(client_factory):
    client, services = client_factory(plan_queue=3)
    release, entered = threading.Event(), threading.Semaphore(0)

    def slow_plan(balls, group="open", game=None):
        entered.release()
        release.wait(WAIT)
        return {"shot": None, "sweep": {}, "balls": np.asarray(balls).tolist()}

    services.planner.plan = slow_plan
    pressed = []
    services.robot.press = pressed.append
    answers = []

    def post_plan():
        answers.append(client.post("/api/plan", json={"balls": SPARSE}))

    planners = [threading.Thread(target=post_plan) for _ in range(3)]
    for t in planners:
        t.start()
    assert entered.acquire(timeout=WAIT) and entered.acquire(timeout=WAIT)
    while services.admission.in_hand < 3:
        threading.Event().wait(0.01)
    over = client.post("/api/plan", json={"balls": SPARSE})
    assert over.status_code == 429 and int(over.headers["retry-after"]) >= 1
    assert over.json()["hint"]

    controls = []

    def press_controls():
        controls.extend([client.post("/api/robot/cancel"), client.post("/api/robot/move"),
                         client.get("/api/status")])

    t = threading.Thread(target=press_controls)
    t.start()
    t.join(WAIT)
    assert not t.is_alive(), "a control waited behind the plans"
    assert [r.status_code for r in controls] == [200, 200, 200]
    assert pressed == ["cancel", "move"] and controls[2].json()["admission"]["refused"] == 1
    release.set()
    for t in planners:
        t.join(WAIT)
    assert sorted(r.status_code for r in answers) == [200, 200, 200]
