"""The robot's end of the PC controller: the links to the machine and the machine in software.

- :mod:`app.robot.bridge` — the µC over pyserial (the byte protocol's PC end);
- :mod:`app.robot.camera` — the camera hub (capture requests out, photos in);
- :mod:`app.robot.retry` — how a hop to the far end is retried, and the
  :class:`~app.robot.retry.LinkTimeout` after the last attempt (used by the bridge and the camera);
- :mod:`app.robot.virtual_robot` — the whole machine in software (firmware on a simulated machine,
  synthetic camera, physics table; its racks come from ``physics.layouts``).

Nothing here imports the server: the parts report through the event hub they are given.
"""
