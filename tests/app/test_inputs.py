"""The one retry rule of the robot's links and the one reader of a user's table state."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app import table_input
from app.robot.retry import LinkTimeout, NoAnswer, until_answered
from physics import table_state
from physics.errors import BadInput
from physics.params import Params


class Hub:
    def __init__(self):
        self.events = []

    def publish(self, type_, **data):
        self.events.append((type_, data))


def test_until_answered_retries_silent_attempts_and_counts_them():
    hub = Hub()

    def attempt(n):
        if n < 3:
            raise NoAnswer(f"silent {n}")
        return "photo"

    assert until_answered(hub, "camera", 5, attempt, "never", "hint") == ("photo", 3)
    assert [d["detail"] for _, d in hub.events] == ["silent 1", "silent 2"]
    assert all(t == "link" and d["state"] == "retry" for t, d in hub.events)


def test_until_answered_gives_up_with_a_link_timeout():
    hub = Hub()

    def attempt(n):
        raise NoAnswer("no receipt")

    with pytest.raises(LinkTimeout) as info:
        until_answered(hub, "mcu", 4, attempt, "the µC is silent", "check the cable")
    assert info.value.to_json() == {"error": "mcu_timeout", "detail": "the µC is silent",
                                    "hint": "check the cable"}
    assert [d["attempt"] for _, d in hub.events] == [1, 2, 3, 4]


def test_a_bug_in_an_attempt_is_not_a_silent_link():
    def attempt(n):
        raise ValueError("bug")

    with pytest.raises(ValueError):
        until_answered(Hub(), "mcu", 3, attempt, "silent", "")


def test_photo_by_name_or_by_bytes():
    assert table_input.is_photo(b"whatever", "table.JPG")
    assert table_input.is_photo(b"\x89PNG\r\n", "upload")
    assert not table_input.is_photo(b"0.5, 0.5\n", "state.txt")


def test_json_list_or_object_and_state_file_read_alike(tmp_path):
    params = Params()
    balls = np.full((16, 2), np.nan)
    balls[0], balls[8] = (0.5, 0.6), (1.8, 0.6)
    rows = table_state.to_json(balls)
    (tmp_path / "list.json").write_text(json.dumps(rows))
    (tmp_path / "object.json").write_text(json.dumps({"balls": rows, "group": "open"}))
    table_state.write(tmp_path / "state.txt", balls)
    for name in ("list.json", "object.json", "state.txt"):
        got, warnings = table_input.read_file(tmp_path / name, params)
        assert np.allclose(got, balls, equal_nan=True, atol=1e-6) and warnings == []


def test_unreadable_inputs_are_bad_input_with_a_hint(tmp_path):
    (tmp_path / "bad.json").write_text("[1, 2")
    for path, code in ((tmp_path / "missing.txt", "bad_input"),
                       (tmp_path / "bad.json", "invalid_table_state")):
        with pytest.raises(BadInput) as info:
            table_input.read_file(path, Params())
        assert info.value.hint and info.value.code == code
