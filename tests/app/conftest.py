"""Fixtures of the app tests: event recorders, a firmware on a pty, a test client (the fast
parameters and the server factory are in ``tests/conftest.py``)."""

from __future__ import annotations

import threading
import time

import pytest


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
def firmware_link(test_params, machine_time_scale):
    """``start(fault=None) -> (link, robot, events)``: the firmware on a simulated machine over a
    pty pair (``link.paths[1]`` is the PC end); closed after the test."""
    from app.robot.virtual_robot import firmware_config, press_held
    from firmware.host import HostRobot, PtyLink

    opened = []

    def start(fault=None, params=test_params):
        events = Recorder()
        link = PtyLink(fault)
        robot = HostRobot(link.paths[0], firmware_config(params, machine_time_scale), events,
                          time_scale=machine_time_scale)
        robot.start()
        robot.press = lambda button: press_held(robot, button, machine_time_scale)
        opened.append((link, robot))
        assert events.wait_for("state", 5, lambda d: d.get("state") == "idle"), "no homing"
        return link, robot, events

    yield start
    for link, robot in opened:
        robot.stop()
        link.close()


@pytest.fixture
def client_factory(services_factory):
    """``client(**settings) -> (TestClient, Services)`` around the real app."""
    from fastapi.testclient import TestClient

    from app.server.app import create_app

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
