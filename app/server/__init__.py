"""The server: what ``poolbot serve`` runs and holds.

- :mod:`app.server.settings` — the settings, and the one place the process environment is read;
- :mod:`app.server.app` — the FastAPI application (routers, error format, lifespan) and
  :mod:`app.server.routes` its routers, :mod:`app.server.deps` their shared dependencies;
- :mod:`app.server.services` — everything a running server holds, started and closed in order;
- :mod:`app.server.pipeline` — the shot pipeline (request → photo → vision → plan → shot frame),
  :mod:`app.server.stages` its vision and planner stages, :mod:`app.server.timeline` the timeline
  of one request (the dashboard's chart is the plan's own sweep);
- :mod:`app.server.schemas` — the HTTP API's request and response models (``/docs``);
- :mod:`app.server.events` — the live event stream; :mod:`app.server.storage` — the run folder;
  :mod:`app.server.jsonable` — plain JSON of what both carry;
- :mod:`app.server.bench_pipeline` — ``poolbot bench pipeline`` on the whole stack.

This package's ``__init__`` imports nothing, so that a command that needs only the settings does
not load FastAPI.
"""
