"""The firmware over real serial ports (pseudo-terminals, socket://), the CLI and the bench."""

import json
import math
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import serial

from firmware import protocol
from firmware.config import DEFAULTS, make_config
from firmware.host import HostRobot, PtyLink, config_from_params
from physics.geometry import table_geometry
from physics.params import Params

ROOT = Path(__file__).resolve().parents[2]
WAIT_S = 20  # generous bound on real-time waits (a loaded CI machine); not a timing assertion
POSITION_TOLERANCE_M = 1e-4
FAST = 20.0  # machine time runs this many times faster than real time in these tests
# At FAST, a receipt timeout this long (machine time) gives the test's PC 2 s of wall time to
# answer, so a loaded machine never makes the firmware resend where a test does not expect it.
PATIENT = make_config({"receipt_timeout": 40.0})


class Events:
    """Thread-safe event sink with waiting."""

    def __init__(self):
        self.items = []
        self.cond = threading.Condition()

    def __call__(self, kind, data):
        with self.cond:
            self.items.append((kind, dict(data)))
            self.cond.notify_all()

    def wait_for(self, kind, timeout=WAIT_S):
        end = time.monotonic() + timeout
        with self.cond:
            while True:
                for k, d in self.items:
                    if k == kind:
                        return d
                left = end - time.monotonic()
                assert left > 0, f"no {kind} event; got {[k for k, _ in self.items]}"
                self.cond.wait(left)


def read_messages(port, parser, want, timeout=WAIT_S):
    got = []
    end = time.monotonic() + timeout
    while len(got) < want:
        assert time.monotonic() < end, f"only {got} from the µC"
        got += parser.feed(port.read(64))
    return got


def pc_serves_one_shot(port, shot_bytes):
    parser = protocol.Parser(protocol.FROM_MCU)
    assert [m.kind for m in read_messages(port, parser, 1)] == ["request"]
    port.write(protocol.RECEIPT_BYTES)
    port.write(shot_bytes)
    assert [m.kind for m in read_messages(port, parser, 1)] == ["receipt"]


def test_firmware_over_a_pseudo_terminal_with_pyserial():
    events = Events()
    with PtyLink() as link:
        robot = HostRobot(link.paths[0], PATIENT, events, time_scale=FAST).start()
        pc = serial.serial_for_url(link.paths[1], baudrate=115200, timeout=0.05)
        try:
            events.wait_for("position")  # homed
            robot.press("shot")
            pc_serves_one_shot(pc, protocol.encode_shot(0.8, 0.45, 2.5, 2))
            done = events.wait_for("shot_executed")
        finally:
            robot.stop()
            pc.close()
    assert done["power"] == 2 and done["pulse_ms"] == 70
    x, y, angle = robot.machine.pose()
    assert abs(x - 0.8) < POSITION_TOLERANCE_M and abs(y - 0.45) < POSITION_TOLERANCE_M
    assert robot.failure is None


def test_lost_receipt_on_the_link_makes_the_firmware_resend():
    dropped = []

    def drop_first_receipt(direction, data):
        if direction == 1 and not dropped and b"\xc8" in data:
            dropped.append(data)
            return data.replace(b"\xc8", b"", 1)
        return data

    events = Events()
    with PtyLink(fault=drop_first_receipt) as link:
        robot = HostRobot(link.paths[0], PATIENT, events, time_scale=FAST).start()
        pc = serial.serial_for_url(link.paths[1], baudrate=115200, timeout=0.05)
        try:
            events.wait_for("position")
            robot.press("shot")
            parser = protocol.Parser(protocol.FROM_MCU)
            read_messages(pc, parser, 1)
            pc.write(protocol.RECEIPT_BYTES)  # lost on the way
            read_messages(pc, parser, 1)  # so the µC asks again
            pc_serves_one_shot_after_request(pc, parser)
            events.wait_for("shot_executed")
        finally:
            robot.stop()
            pc.close()
    sent = [d["message"] for k, d in events.items if k == "sent"]
    assert sent[:2] == ["request", "request"]


def pc_serves_one_shot_after_request(pc, parser):
    pc.write(protocol.RECEIPT_BYTES + protocol.encode_shot(0.3, 0.3, 0.1, 1))
    (receipt,) = read_messages(pc, parser, 1)
    assert receipt.kind == "receipt"


def test_firmware_over_socket_url():
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    events = Events()
    robot = HostRobot(f"socket://127.0.0.1:{port}", PATIENT, events, time_scale=FAST).start()
    conn, _ = server.accept()
    conn.settimeout(WAIT_S)
    try:
        events.wait_for("position")
        robot.press("shot")
        assert conn.recv(1) == b"\x37"
        conn.sendall(protocol.RECEIPT_BYTES + protocol.encode_shot(0.5, 0.5, 0.0, 3))
        assert conn.recv(1) == b"\xc8"
        events.wait_for("shot_executed")
    finally:
        robot.stop()
        conn.close()
        server.close()


def run_cli(*args, stdin=""):
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        cwd=ROOT,
        input=stdin,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_firmware_on_a_pty_prints_json_events(tmp_path):
    params = tmp_path / "poolbot.toml"
    params.write_text("[serial]\nreceipt_timeout = 40.0\n")  # see PATIENT
    command = ["firmware", "--port", "pty", "--time-scale", "20", "--params", str(params)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", *command],
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []
    try:
        first = json.loads(proc.stdout.readline())
        assert first["event"] == "port"
        pc = serial.serial_for_url(first["path"], baudrate=115200, timeout=0.05)
        proc.stdin.write("dance\nshot\n")
        proc.stdin.flush()
        pc_serves_one_shot(pc, protocol.encode_shot(float("nan"), 0.5, 1.0, 2))
        while True:
            line = proc.stdout.readline()
            assert line, "the command ended early"
            lines.append(json.loads(line))
            if lines[-1]["event"] == "error" and lines[-1]["code"] == "bad_shot":
                break
        proc.stdin.write("quit\n")
        proc.stdin.flush()
        rest, err = proc.communicate(timeout=WAIT_S)
        pc.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    lines += [json.loads(line) for line in rest.splitlines()]
    assert proc.returncode == 0, err
    kinds = [e["event"] for e in lines]
    assert "bad_button" in [e.get("code") for e in lines]
    assert "state" in kinds and "sent" in kinds and "received" in kinds
    (shot,) = [e for e in lines if e["event"] == "received" and e["message"] == "shot"]
    assert shot["x"] is None  # NaN prints as null: every line is strict JSON


def test_cli_firmware_bad_port_is_exit_2_with_a_hint():
    result = run_cli("firmware", "--port", "/dev/no-such-port")
    assert result.returncode == 2
    assert "cannot open serial port" in result.stderr and "hint:" in result.stderr


def test_bench_firmware_worst_case_within_the_motion_budget():
    result = run_cli("bench", "firmware", "--json")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert figures["within_budget"] is True
    assert figures["worst_case_motion_s"] + figures["strike_s"] <= figures["motion_budget_s"]
    assert figures["final_pose_error_m"] < POSITION_TOLERANCE_M
    assert figures["peak_step_rate"]["total"] > 0


def test_firmware_defaults_match_the_physics_parameters():
    params = Params()
    limits = table_geometry(params)  # the machine limits derived from the default table
    assert DEFAULTS["x_range"] == tuple(limits.x_range)
    assert DEFAULTS["y_range"] == tuple(limits.y_range)
    assert tuple(map(tuple, DEFAULTS["park_positions"])) == tuple(
        map(tuple, limits.park_positions)
    )
    assert DEFAULTS["receipt_timeout"] == params.serial.receipt_timeout
    assert DEFAULTS["attempts"] == params.serial.attempts


def test_config_from_params_follows_the_parameters_file(tmp_path):
    toml = tmp_path / "poolbot.toml"
    toml.write_text("[serial]\nreceipt_timeout = 0.25\nattempts = 3\n")
    config = config_from_params(Params.load(toml))
    assert config.receipt_timeout_us == 250_000 and config.attempts == 3
    assert config.park_positions == make_config().park_positions
    assert math.isclose(config.x_range[1], table_geometry(Params()).x_range[1])
