"""The API's schema layer: every route has its request and response models in the OpenAPI
document, real answers validate against them, and the descriptions point to nothing a user
lacks (no design file)."""

from __future__ import annotations

import json

from app.server import schemas

SPARSE_TABLE = [[0.5, 0.46], [1.2, 0.5], None, None, None, None, None, None, [1.0, 0.7],
                [1.4, 0.3], None, None, None, None, None, None]
BODY_ROUTES = {("post", "/api/camera/frame"), ("post", "/api/detect"), ("post", "/api/plan")}


def test_every_route_has_its_models(client_factory):
    client, _ = client_factory(camera="phone")
    spec = client.get("/openapi.json").json()
    assert "DESIGN" not in json.dumps(spec)
    for path, methods in spec["paths"].items():
        for method, op in methods.items():
            ok = op["responses"].get("200") or op["responses"].get("202")
            assert ok, (method, path)
            assert ok.get("content"), (method, path, "no answer documented")
            schema = next((c["schema"] for c in ok["content"].values() if c.get("schema")),
                          None)
            if path != "/api/photo/{name}":
                assert schema and schema != {"type": "object", "additionalProperties": True}, (
                    method, path, "answer typed as a generic object")
            for status, r in op["responses"].items():
                if status[0] == "4":
                    ref = r["content"]["application/json"]["schema"]["$ref"]
                    assert ref.endswith("/ErrorOut"), (method, path, status)
            if (method, path) in BODY_ROUTES:
                assert op["requestBody"]["content"], (method, path)
    plan_body = spec["paths"]["/api/plan"]["post"]["requestBody"]["content"]
    assert set(plan_body["application/json"]["schema"]["properties"]) == {"balls", "group"}
    assert "image/jpeg" in plan_body


def test_real_answers_validate_against_their_models(client_factory):
    client, _ = client_factory(camera="phone")
    schemas.Status.model_validate(client.get("/api/status").json())
    plan = client.post("/api/plan", json={"balls": SPARSE_TABLE, "group": "open"})
    assert plan.status_code == 200, plan.text
    model = schemas.Plan.model_validate(plan.json())
    assert model.shot is not None and 0 <= model.shot.angle < 6.2832
    schemas.Status.model_validate(client.get("/api/status").json())
    pressed = client.post("/api/robot/move")
    schemas.RobotPressed.model_validate(pressed.json())
    bad = client.post("/api/plan", json={"balls": [[0.5, 0.5]]})
    schemas.ErrorOut.model_validate(bad.json())
    schemas.PlanRequest.model_validate({"balls": SPARSE_TABLE, "group": "solids"})


def test_docs_page_is_served_locally(client_factory):
    client, _ = client_factory(camera="phone")
    page = client.get("/docs")
    assert page.status_code == 200 and "/web/docs.js" in page.text
    assert "cdn" not in page.text.lower() and "https://" not in page.text
    assert "https://" not in client.get("/web/docs.js").text
