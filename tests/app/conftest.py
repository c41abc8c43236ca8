"""Fixtures of the app tests: event recorders, fast link parameters, a firmware on a pty."""

from __future__ import annotations

import threading
import time

import pytest

from physics.params import Params

# Link timings short enough for tests; the protocol logic is the same at any timeout.
FAST_SERIAL = {"receipt_timeout": 0.15, "attempts": 5, "photo_timeout": 0.3}
MACHINE_TIME_SCALE = 20.0  # the simulated machine runs 20 × faster than life


class Recorder:
    """Collects ``(kind, data)`` events from any thread; ``wait_for`` blocks until one matches."""

    def __init__(self):
        self.events: list[tuple[str, dict]] = []
        self._cond = threading.Condition()

    def __call__(self, kind: str, data: dict) -> None:
        with self._cond:
            self.events.append((kind, dict(data)))
            self._cond.notify_all()

    def hub_listener(self, event: dict) -> None:
        self(event["type"], event)

    def kinds(self) -> list[str]:
        with self._cond:
            return [k for k, _ in self.events]

    def of(self, kind: str) -> list[dict]:
        with self._cond:
            return [d for k, d in self.events if k == kind]

    def wait_for(self, kind: str, timeout: float, where=lambda d: True) -> dict | None:
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for k, d in self.events:
                    if k == kind and where(d):
                        return d
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)


@pytest.fixture
def recorder():
    return Recorder()


@pytest.fixture
def fast_params() -> Params:
    return Params().with_values({"serial": FAST_SERIAL})


@pytest.fixture
def firmware_link(fast_params):
    """``start(fault=None) -> (link, robot, events)``: the firmware on a simulated machine over a
    pty pair (``link.paths[1]`` is the PC end); closed after the test."""
    from app.virtual_robot import firmware_config, press_held
    from firmware.host import HostRobot, PtyLink

    opened = []

    def start(fault=None, params=fast_params):
        events = Recorder()
        link = PtyLink(fault)
        robot = HostRobot(link.paths[0], firmware_config(params, MACHINE_TIME_SCALE), events,
                          time_scale=MACHINE_TIME_SCALE)
        robot.start()
        robot.press = lambda button: press_held(robot, button, MACHINE_TIME_SCALE)
        opened.append((link, robot))
        assert events.wait_for("state", 5, lambda d: d.get("state") == "idle"), "no homing"
        return link, robot, events

    yield start
    for link, robot in opened:
        robot.stop()
        link.close()


# Planner settings small enough for a 2-core CI machine: a coarse sweep (the exact ghost-ball
# directions are always added), a robustness stage of one 8-shot batch.
TEST_PLANNER = {"angle_step_deg": 30.0, "robust_top": 2, "robust_samples": 4,
                "alternatives": 1}


@pytest.fixture(scope="session")
def test_params() -> Params:
    return Params().with_values({"serial": FAST_SERIAL, "planner": TEST_PLANNER})


@pytest.fixture
def services_factory(tmp_path, test_params):
    """``start(**settings) -> Services`` on a fresh data folder; all closed after the test."""
    from app.services import Services
    from app.settings import make_settings

    started = []

    def start(**kw):
        kw.setdefault("params", test_params)
        kw.setdefault("warm_planner", False)
        kw.setdefault("robot_time_scale", MACHINE_TIME_SCALE)
        kw.setdefault("seed", 1)
        services = Services.start(make_settings(data_dir=tmp_path / "data", **kw))
        started.append(services)
        return services

    yield start
    for services in started:
        services.close()


@pytest.fixture
def client_factory(services_factory):
    """``client(**settings) -> (TestClient, Services)`` around the real app."""
    from fastapi.testclient import TestClient

    from app.server import create_app

    clients = []

    def make(**kw):
        services = services_factory(**kw)
        client = TestClient(create_app(services=services))
        client.__enter__()
        clients.append(client)
        return client, services

    yield make
    for client in clients:
        client.__exit__(None, None, None)
