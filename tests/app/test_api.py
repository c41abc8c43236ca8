"""The HTTP API through the real app (TestClient): pages, status, the access token, upload
limits, bad input of every kind as 4xx with a hint, the JSON plan, the robot buttons."""

from __future__ import annotations

import json

import pytest

SPARSE_TABLE = [[0.5, 0.46], [1.2, 0.5], None, None, None, None, None, None, [1.0, 0.7],
                [1.4, 0.3], None, None, None, None, None, None]


def assert_error(response, status: int, code: str | None = None):
    assert response.status_code == status, response.text
    body = response.json()
    assert set(body) >= {"error", "detail", "hint"}, body
    assert body["detail"] and body["hint"], body
    if code:
        assert body["error"] == code, body
    return body


def test_pages_and_static_modules(client_factory):
    client, _ = client_factory(camera="phone")
    for path in ("/", "/camera"):
        r = client.get(path)
        assert r.status_code == 200 and "text/html" in r.headers["content-type"]
    assert "<pool-table" in client.get("/").text
    r = client.get("/web/dashboard.js")
    assert r.status_code == 200 and "javascript" in r.headers["content-type"]
    assert client.get("/docs").status_code == 200


def test_status_of_the_virtual_robot(client_factory):
    client, services = client_factory(camera="phone")
    body = client.get("/api/status").json()
    assert body["links"]["mcu"]["connected"] is True
    assert body["links"]["camera"] == {**body["links"]["camera"], "kind": "phone",
                                       "connected": False}
    assert body["virtual"] is True and body["auth"] is False
    assert body["last_plan"] is None
    assert body["game"]["group"] == "open"
    assert len(body["robot"]["balls"]) == 16


def test_token_is_required_off_loopback(client_factory):
    client, services = client_factory(host="0.0.0.0", camera="phone")
    token = services.settings.token
    assert token
    assert_error(client.post("/api/robot/move"), 401, "unauthorized")
    assert_error(client.post("/api/robot/move", headers={"X-Poolbot-Token": "nope"}), 401)
    assert_error(client.post("/api/plan", json={"balls": SPARSE_TABLE}), 401)
    assert_error(client.post("/api/camera/frame", content=b"x"), 401)
    bearer = {"Authorization": f"Bearer {token}"}
    assert client.post("/api/robot/move", headers=bearer).status_code == 200
    assert client.post(f"/api/robot/move?token={token}").status_code == 200
    assert client.get("/api/status").json()["auth"] is True  # reading needs no token


def test_upload_limit(client_factory, test_params):
    params = test_params.with_values({"serial": {"upload_limit": 1000}})
    client, _ = client_factory(camera="phone", params=params)
    big = b"\xff\xd8" + b"0" * 2000
    assert_error(client.post("/api/camera/frame", content=big,
                             headers={"content-type": "image/jpeg"}), 413, "too_large")

    def chunked():  # no Content-Length: the limit is enforced while reading
        for _ in range(4):
            yield b"0" * 500

    assert_error(client.post("/api/detect", content=chunked()), 413, "too_large")
    assert_error(client.post("/api/plan", files={"file": ("t.jpg", big, "image/jpeg")}), 413)


def test_not_an_image_is_a_4xx_with_a_hint(client_factory):
    client, _ = client_factory(camera="phone")
    for route in ("/api/camera/frame", "/api/detect", "/api/plan"):
        r = client.post(route, content=b"hello, I am text", headers={"content-type": "image/jpeg"})
        assert 400 <= r.status_code < 500, (route, r.text)
        assert_error(r, r.status_code)
    r = client.post("/api/detect", files={"file": ("x.png", b"\x89PNG broken", "image/png")})
    assert 400 <= r.status_code < 500
    assert_error(client.post("/api/detect", files={"other": ("x.png", b"x", "image/png")}), 400,
                 "no_image")
    assert_error(client.post("/api/detect", content=b""), 415, "bad_image")


@pytest.mark.parametrize("body, status, code", [
    ({"balls": [[0.5, 0.5]] * 3}, 422, "invalid_table_state"),
    ({"balls": SPARSE_TABLE[:1] + [[0.5, 0.46]] + SPARSE_TABLE[2:]}, 422, "invalid_table_state"),
    ({"balls": [None] * 16}, 422, "invalid_table_state"),
    ({"balls": SPARSE_TABLE, "group": "plaids"}, 400, None),
    ([1, 2, 3], 400, None),
])
def test_bad_table_states(client_factory, body, status, code):
    client, _ = client_factory(camera="phone")
    assert_error(client.post("/api/plan", json=body), status, code)


def test_invalid_json_body(client_factory):
    client, _ = client_factory(camera="phone")
    r = client.post("/api/plan", content=b"{not json", headers={"content-type": "application/json"})
    assert_error(r, 400)


def test_json_plan_is_planned_and_kept(client_factory):
    client, services = client_factory(camera="phone")
    r = client.post("/api/plan", json={"balls": SPARSE_TABLE, "group": "solids"})
    assert r.status_code == 200, r.text
    plan = r.json()
    assert set(plan) >= {"shot", "score", "success_probability", "predicted", "paths",
                         "alternatives", "balls", "timings"}
    assert plan["shot"] is not None and plan["shot"]["power"] in (1, 2, 3)
    assert plan["balls"] == SPARSE_TABLE
    files = sorted(p.name for p in services.store.root.iterdir())
    assert any(n.endswith("-api-plan.json") for n in files), files
    assert any(n.endswith("-api-state.txt") for n in files), files
    saved = next(services.store.root.glob("*-api-plan.json"))
    assert json.loads(saved.read_text())["shot"] == plan["shot"]
    assert client.get("/api/status").json()["last_plan"]["shot"] == plan["shot"]


def test_no_shot_on_a_table_with_only_the_cue_ball(client_factory):
    client, _ = client_factory(camera="phone")
    r = client.post("/api/plan", json={"balls": [[0.5, 0.46]] + [None] * 15})
    assert r.status_code == 200
    plan = r.json()
    assert plan["shot"] is None and plan["hint"]


def test_robot_buttons_need_the_virtual_robot(client_factory, firmware_link):
    link, _, _ = firmware_link()
    client, _ = client_factory(serial=link.paths[1])
    assert_error(client.post("/api/robot/shot"), 409, "no_robot")
    assert client.get("/api/status").json()["virtual"] is False


def test_unknown_routes_and_photos(client_factory):
    client, _ = client_factory(camera="phone")
    assert_error(client.get("/api/nothing"), 404)
    assert_error(client.get("/api/photo/..%2Fevents.jsonl"), 404)
    assert_error(client.get("/api/photo/events.jsonl"), 404, "not_found")
