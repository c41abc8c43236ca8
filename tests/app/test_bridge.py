"""The µC bridge against the real firmware on its simulated machine, over a real pseudo-terminal
pair opened with real pyserial on both ends: requests, receipts, shots, lost and garbled bytes,
a silent µC, cancel while the PC is planning, and ``poolbot firmware`` as a subprocess."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import threading
import time

import pytest

from app.robot.bridge import MicroBridge
from app.robot.retry import LinkTimeout
from app.server.events import EventHub
from firmware import protocol
from firmware.host import PtyLink

REQUEST_WAIT = 5.0  # s allowed for a button press to become a 55 on the PC side
SHOT_WAIT = 20.0  # s allowed for the simulated machine to move and strike (at 20 × speed)
# A reachable shot: striker tip near the home corner, pointing along +x, medium power.
SHOT = (0.30, 0.25, 0.0, 2)
POSITION_TOLERANCE = 1e-9  # m: the executed shot carries the numbers sent, bit for bit


class Requests:
    """Counts the bridge's on_request calls."""

    def __init__(self):
        self.count = 0
        self.event = threading.Event()

    def __call__(self):
        self.count += 1
        self.event.set()


def make_bridge(url, params, hub=None):
    requests = Requests()
    bridge = MicroBridge(url, hub or EventHub(), params, on_request=requests)
    bridge.start()
    return bridge, requests


def test_request_is_receipted_and_the_shot_executed(firmware_link, test_params):
    link, robot, events = firmware_link()
    bridge, requests = make_bridge(link.paths[1], test_params)
    try:
        robot.press("shot")
        assert requests.event.wait(REQUEST_WAIT), "the 55 never reached the PC"
        # The PC's receipt lets the µC wait for the shot instead of resending.
        assert events.wait_for("state", REQUEST_WAIT, lambda d: d["state"] == "awaiting_shot")
        assert requests.count == 1
        attempts = bridge.send_shot(*SHOT)
        assert attempts == 1
        done = events.wait_for("shot_executed", SHOT_WAIT)
        assert done is not None, events.kinds()
        assert abs(done["x"] - SHOT[0]) < POSITION_TOLERANCE
        assert abs(done["y"] - SHOT[1]) < POSITION_TOLERANCE
        assert done["power"] == SHOT[3]
    finally:
        bridge.close()


def is_shot_frame(data: bytes) -> bool:
    """A shot frame of either protocol version (v2 is what the bridge and firmware agree)."""
    v1 = data[:1] == bytes([protocol.SHOT_HEADER])
    return v1 or (data[:1] == bytes([protocol.V2_START]) and data[3:4] == b"\x04")


def is_receipt(data: bytes) -> bool:
    v2 = data[:1] == bytes([protocol.V2_START]) and data[3:4] == b"\x03" and len(data) == 7
    return data == protocol.RECEIPT_BYTES or v2


def test_lost_shot_frame_is_resent(firmware_link, test_params):
    dropped = {"frames": 0}

    def lose_first_frame(direction, data):
        # direction 1: bytes the PC wrote. Drop the first whole shot frame in flight.
        if direction == 1 and is_shot_frame(data) and not dropped["frames"]:
            dropped["frames"] += 1
            return b""
        return data

    link, robot, events = firmware_link(lose_first_frame)
    bridge, requests = make_bridge(link.paths[1], test_params)
    try:
        robot.press("shot")
        assert requests.event.wait(REQUEST_WAIT)
        assert events.wait_for("state", REQUEST_WAIT, lambda d: d["state"] == "awaiting_shot")
        assert bridge.send_shot(*SHOT) == 2
        assert dropped["frames"] == 1
        assert events.wait_for("shot_executed", SHOT_WAIT) is not None
    finally:
        bridge.close()


def test_garbled_bytes_before_a_request_are_ignored(firmware_link, test_params):
    def garble(direction, data):
        # Line noise before every byte the µC sends: values that are no header to the PC
        # (170 included: the PC never expects a shot frame, so it cannot swallow the 55).
        return bytes([0x00, 0xFF, protocol.SHOT_HEADER, 0x13]) + data if direction == 0 else data

    link, robot, events = firmware_link(garble)
    bridge, requests = make_bridge(link.paths[1], test_params)
    try:
        robot.press("shot")
        assert requests.event.wait(REQUEST_WAIT)
        assert events.wait_for("state", REQUEST_WAIT, lambda d: d["state"] == "awaiting_shot")
        assert bridge.send_shot(*SHOT) == 1
        assert events.wait_for("shot_executed", SHOT_WAIT) is not None
        assert bridge.garbage >= 4
    finally:
        bridge.close()


def test_lost_receipt_makes_the_mcu_resend_and_the_pc_answers_once(firmware_link, test_params):
    lost = {"receipts": 0}

    def lose_first_receipt(direction, data):
        if direction == 1 and is_receipt(data) and not lost["receipts"]:
            lost["receipts"] += 1
            return b""
        return data

    link, robot, events = firmware_link(lose_first_receipt)
    hub = EventHub()
    bridge, requests = make_bridge(link.paths[1], test_params, hub)
    try:
        robot.press("shot")
        assert events.wait_for("state", REQUEST_WAIT, lambda d: d["state"] == "awaiting_shot")
        # The µC resent its request; the bridge receipted both but it is one request (v2: the
        # same sequence number; v1: within the request cooldown).
        # On a loaded machine a late receipt may cost one more resend: at least one resend,
        # and still one request.
        sent = [d for d in events.of("sent") if d["message"] == "request"]
        assert len(sent) >= 2, sent
        assert requests.count == 1
        assert lost["receipts"] == 1
        assert bridge.send_shot(*SHOT) == 1
        assert events.wait_for("shot_executed", SHOT_WAIT) is not None
    finally:
        bridge.close()


def test_silent_mcu_gives_up_after_five_attempts(test_params):
    with PtyLink() as link:  # nobody on the far end: every frame vanishes
        hub = EventHub()
        seen = []
        hub.listen(seen.append)
        bridge, _ = make_bridge(link.paths[1], test_params, hub)
        try:
            t0 = time.monotonic()
            with pytest.raises(LinkTimeout) as info:
                bridge.send_shot(*SHOT)
            elapsed = time.monotonic() - t0
        finally:
            bridge.close()
    s = test_params.serial
    assert info.value.link == "mcu"
    assert info.value.hint
    assert bridge.shots_sent == s.attempts
    retries = [e for e in seen if e["type"] == "link" and e.get("state") == "retry"]
    assert len(retries) == s.attempts
    assert elapsed >= s.attempts * s.receipt_timeout


def test_shot_after_cancel_is_receipted_and_ignored(firmware_link, test_params):
    """Cancel while the PC plans (seed §2.5): the plan finishes and is sent, the µC ignores it."""
    link, robot, events = firmware_link()
    bridge, requests = make_bridge(link.paths[1], test_params)
    try:
        robot.press("shot")
        assert requests.event.wait(REQUEST_WAIT)
        assert events.wait_for("state", REQUEST_WAIT, lambda d: d["state"] == "awaiting_shot")
        robot.press("cancel")  # the user cancels while the PC is "planning"
        assert events.wait_for("cancel", REQUEST_WAIT) is not None
        assert bridge.send_shot(*SHOT) == 1  # still receipted
        ignored = events.wait_for("shot_ignored", REQUEST_WAIT)
        assert ignored is not None and ignored["reason"] == "cancelled"
        assert not events.of("shot_executed")
    finally:
        bridge.close()


def test_invalid_shot_is_receipted_and_not_executed(firmware_link, test_params):
    link, robot, events = firmware_link()
    bridge, requests = make_bridge(link.paths[1], test_params)
    try:
        robot.press("shot")
        assert events.wait_for("state", REQUEST_WAIT, lambda d: d["state"] == "awaiting_shot")
        assert bridge.send_shot(0.3, 0.25, 7.0, 2) == 1  # angle outside [0, 2π)
        err = events.wait_for("error", REQUEST_WAIT)
        assert err is not None and err["code"] == "bad_shot"
        assert not events.of("shot_executed")
    finally:
        bridge.close()


def test_bridge_against_poolbot_firmware_subprocess(test_params, tmp_path):
    """``poolbot firmware --port pty`` as a separate process, driven through its stdin."""
    params_file = tmp_path / "poolbot.toml"
    params_file.write_text(
        "[serial]\n" + "".join(f"{k} = {v}\n" for k, v in
                               {"receipt_timeout": 0.15, "attempts": 5}.items())
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "firmware", "--port", "pty", "--time-scale", "20",
         "--params", str(params_file)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1,
    )
    lines: list[dict] = []
    got = threading.Condition()

    def read():
        for line in proc.stdout:
            with got:
                lines.append(json.loads(line))
                got.notify_all()

    def wait(pred, timeout):
        with got:
            return got.wait_for(lambda: any(pred(e) for e in lines), timeout)

    threading.Thread(target=read, daemon=True).start()
    bridge = None
    try:
        assert wait(lambda e: e["event"] == "port", REQUEST_WAIT), lines
        path = next(e["path"] for e in lines if e["event"] == "port")
        assert wait(lambda e: e.get("state") == "idle", REQUEST_WAIT), lines
        bridge, requests = make_bridge(path, test_params)
        proc.stdin.write("shot\n")
        proc.stdin.flush()
        assert requests.event.wait(REQUEST_WAIT), lines
        assert wait(lambda e: e.get("state") == "awaiting_shot", REQUEST_WAIT), lines
        assert bridge.send_shot(*SHOT) == 1
        assert wait(lambda e: e["event"] == "shot_executed", SHOT_WAIT), lines
        executed = next(e for e in lines if e["event"] == "shot_executed")
        assert math.isclose(executed["angle"], SHOT[2], abs_tol=POSITION_TOLERANCE)
        proc.stdin.write("quit\n")
        proc.stdin.flush()
        assert proc.wait(10) == 0
    finally:
        if bridge is not None:
            bridge.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
