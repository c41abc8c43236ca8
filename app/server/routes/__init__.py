"""One router per resource of the HTTP API (DESIGN.md): pages, camera, plan/detect, status,
events, robot."""
