"""The PC controller, in three parts:

- :mod:`app.cli` — the ``poolbot`` command line, one module per subcommand;
- :mod:`app.server` — the FastAPI server and everything a running server holds (settings, the
  shot pipeline and its stages, the event stream, the run folder, the HTTP routes);
- :mod:`app.robot` — the machine's end: the µC bridge, the camera hub, the virtual robot, and
  the one retry rule of their links.

:mod:`app.table_input` (a table state from a photo, JSON or a table-state file) is shared by the
command line and the server.
"""
