"""Shared test setup: JAX on the CPU, and a persistent compilation cache in ``.jax-cache/`` of
the checkout (ignored by git; tests neither read nor fill the user's own cache, and a second run
reuses the first one's programs); the fast parameters and the server factory of the app and
browser tests."""

import os
from pathlib import Path

import pytest
from hypothesis import settings

# Property tests assert behaviour, never speed: no per-example deadline (a loaded CI machine
# took one example of the protocol's resync past hypothesis's default 200 ms).
settings.register_profile("poolbot", deadline=None)
settings.load_profile("poolbot")

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("POOLBOT_JAX_CACHE", str(Path(__file__).resolve().parents[1] / ".jax-cache"))

import physics  # noqa: E402, F401  (physics.jaxconfig: JAX configured before any test imports it)

# Link timings short enough for tests; the protocol logic is the same at any timeout.
FAST_SERIAL = {"receipt_timeout": 0.15, "attempts": 5, "photo_timeout": 0.3}
# Planner settings small enough for a 2-core CI machine: a coarse sweep (the exact ghost-ball
# directions are always added), a robustness stage of one 8-shot batch.
TEST_PLANNER = {"angle_step_deg": 30.0, "robust_top": 2, "robust_samples": 4, "alternatives": 1}
MACHINE_TIME_SCALE = 20.0  # the simulated machine runs 20 × faster than life


@pytest.fixture(scope="session")
def machine_time_scale() -> float:
    return MACHINE_TIME_SCALE


@pytest.fixture(scope="session")
def test_params():
    from physics.params import Params

    return Params().with_values({"serial": FAST_SERIAL, "planner": TEST_PLANNER})


ROBOT_HOMING_WAIT = 60.0  # s for the virtual machine's power-on homing (well under 1 s at 20x)


def _homed(services) -> None:
    """Wait until the virtual machine has homed: a press during ``homing`` is ignored, as on the
    real firmware, and a test that pressed at once on a loaded machine waited for nothing."""
    import time

    robot = services.robot
    deadline = time.monotonic() + ROBOT_HOMING_WAIT
    while robot is not None and robot.state in ("off", "homing"):
        assert time.monotonic() < deadline, f"the virtual machine is still {robot.state}"
        time.sleep(0.01)


@pytest.fixture
def services_factory(tmp_path, test_params):
    """``start(**settings) -> Services`` on a fresh data folder; all closed after the test."""
    from app.server.services import Services
    from app.server.settings import make_settings

    started = []

    def start(**kw):
        kw.setdefault("params", test_params)
        kw.setdefault("warm_planner", False)
        kw.setdefault("robot_time_scale", MACHINE_TIME_SCALE)
        kw.setdefault("seed", 1)
        services = Services.start(make_settings(data_dir=tmp_path / "data", **kw))
        started.append(services)
        _homed(services)
        return services

    yield start
    for services in started:
        services.close()
