"""The PC controller: CLI, FastAPI server, µC bridge, camera, virtual robot."""
