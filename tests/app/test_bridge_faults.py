"""The µC bridge against a fake serial port: a silent board, a noisy board (random bytes, a
flood of 55s), an unplugged board, and a board speaking protocol v2 (negotiation, resent frames,
error reports)."""

from __future__ import annotations

import random
import threading
import time

import pytest
import serial

from app.robot.bridge import MicroBridge
from app.robot.retry import LinkTimeout
from app.server.events import EventHub
from firmware import protocol
from firmware.link import ROLE_MCU, Link

WAIT_S = 10.0  # generous bound on waits for the reader thread (a loaded machine)
SHOT = (0.30, 0.25, 0.0, 2)
FLOOD = 100_000
# Bounds for a flood that the reader may take in one read or spread over several seconds:
# one accepted request per REQUEST_COOLDOWN and one receipt per half receipt timeout of it.
FLOOD_READ_S = 5.0


class FakeBoard:
    """A fake serial port and what is behind it. ``send(bytes)`` puts bytes on the line for the
    PC; ``written`` keeps what the PC wrote; ``answer(data)`` (None: a silent board) is called
    with each write and may ``send``; ``unplug()``/``plug()`` make reads and opens fail."""

    def __init__(self, answer=None):
        self.answer = answer
        self.incoming = bytearray()
        self.written: list[bytes] = []
        self.unplugged = False
        self.opened = 0
        self.cond = threading.Condition()

    def send(self, data: bytes) -> None:
        with self.cond:
            self.incoming += data
            self.cond.notify_all()

    def unplug(self) -> None:
        with self.cond:
            self.unplugged = True
            self.cond.notify_all()

    def plug(self) -> None:
        self.unplugged = False

    def opener(self, url, baudrate, timeout):
        if self.unplugged:
            raise serial.SerialException(f"could not open port {url}: no such device")
        self.opened += 1
        return FakePort(self, timeout)

    def sent_by_pc(self) -> bytes:
        return b"".join(self.written)


class FakePort:
    def __init__(self, board: FakeBoard, timeout: float):
        self.board = board
        self.timeout = timeout
        self.is_open = True

    @property
    def in_waiting(self) -> int:
        if self.board.unplugged:
            raise serial.SerialException("device reports readiness to read but returned no data")
        return len(self.board.incoming)

    def read(self, n: int = 1) -> bytes:
        board = self.board
        with board.cond:
            board.cond.wait_for(lambda: board.incoming or board.unplugged, self.timeout)
            if board.unplugged:
                raise serial.SerialException("read failed: the device was unplugged")
            data = bytes(board.incoming[:n])
            del board.incoming[:n]
            return data

    def write(self, data: bytes) -> int:
        if self.board.unplugged:
            raise serial.SerialException("write failed: the device was unplugged")
        self.board.written.append(bytes(data))
        if self.board.answer is not None:
            self.board.answer(bytes(data))
        return len(data)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.is_open = False


class Counter:
    def __init__(self):
        self.count = 0
        self.event = threading.Event()

    def __call__(self):
        self.count += 1
        self.event.set()


@pytest.fixture
def bridges(test_params):
    made = []

    def make(board, **kw):
        hub = EventHub()
        events: list[dict] = []
        hub.listen(events.append)
        requests = Counter()
        bridge = MicroBridge("fake://board", hub, test_params, on_request=requests,
                             opener=board.opener, **kw)
        bridge.start()
        made.append(bridge)
        return bridge, requests, events

    yield make
    for bridge in made:
        bridge.close()


def wait_until(done, timeout=WAIT_S):
    end = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)


def test_a_silent_board_times_out_and_the_status_says_silent_not_disconnected(bridges):
    board = FakeBoard()  # the port opens, nothing ever answers
    bridge, requests, events = bridges(board)
    with pytest.raises(LinkTimeout):
        bridge.send_shot(*SHOT)
    status = bridge.status()
    assert status["connected"] is True and status["silent"] is True
    assert status["error"].startswith("board silent")
    assert any(e["type"] == "link" and e.get("state") == "silent" for e in events)
    board.send(protocol.REQUEST_BYTES)  # the board speaks again
    wait_until(lambda: not bridge.status()["silent"])
    assert bridge.status()["error"] is None and requests.count == 1


def test_a_flood_of_55_gives_bounded_requests_receipts_and_events(bridges, test_params):
    board = FakeBoard()
    bridge, requests, events = bridges(board)
    wait_until(lambda: board.written)  # the hello on opening
    board.written.clear()
    events.clear()
    t0 = time.monotonic()
    board.send(protocol.REQUEST_BYTES * FLOOD)
    wait_until(lambda: not board.incoming)
    wait_until(lambda: bridge.link.requests + bridge.link.requests_merged == FLOOD)
    spread = max(time.monotonic() - t0, 0.05)
    assert spread < FLOOD_READ_S
    receipt_interval = test_params.serial.receipt_timeout / 2
    assert requests.count <= spread / 1.0 + 1  # one request per cooldown
    assert board.sent_by_pc().count(protocol.RECEIPT_BYTES) <= spread / receipt_interval + 1
    assert len(events) <= 3 * (spread / 1.0 + 1) + 2  # per request: mcu + a few link events
    status = bridge.status()
    assert status["noisy"] and status["warning"].startswith("noisy link")
    assert status["link"]["requests_merged"] == FLOOD - requests.count


def test_random_bytes_from_the_board_are_counted_and_make_few_requests(bridges):
    board = FakeBoard()
    bridge, requests, events = bridges(board)
    rng = random.Random(3)
    noise = bytes(rng.randrange(256) for _ in range(FLOOD))
    t0 = time.monotonic()
    board.send(noise)
    wait_until(lambda: not board.incoming)
    wait_until(lambda: bridge.garbage + bridge.link.requests + bridge.link.requests_merged
               + bridge.link.stray_receipts >= FLOOD - 64)
    spread = max(time.monotonic() - t0, 0.05)
    assert requests.count <= spread / 1.0 + 1
    status = bridge.status()
    assert status["garbage"] > FLOOD * 0.9 and status["noisy"]
    assert len([e for e in events if e["type"] == "link"]) <= 4  # noisy once, not per byte


def test_an_unplugged_board_is_reported_down_then_reopened(bridges):
    board = FakeBoard()
    bridge, requests, events = bridges(board)
    assert bridge.status()["connected"]
    board.unplug()
    wait_until(lambda: not bridge.status()["connected"])
    assert "failed" in bridge.status()["error"]
    with pytest.raises(LinkTimeout):  # a shot meanwhile is lost, and not called "silent"
        bridge.send_shot(*SHOT)
    assert not bridge.status()["silent"]
    hellos_before = board.sent_by_pc().count(protocol.encode_hello(False))
    board.plug()
    wait_until(lambda: bridge.status()["connected"], WAIT_S + 2)
    assert board.opened == 2 and bridge.status()["error"] is None
    wait_until(lambda: board.sent_by_pc().count(protocol.encode_hello(False)) > hellos_before)
    board.send(protocol.REQUEST_BYTES)
    assert requests.event.wait(WAIT_S)


class V2Board:
    """A board speaking v2 through ``firmware.link`` behind a ``FakeBoard``."""

    def __init__(self, receipt_shots=True):
        self.board = FakeBoard(self._answer)
        self.link = Link(ROLE_MCU, self.board.send)
        self.receipt_shots = receipt_shots
        self.shots = []
        self.errors = []

    def _answer(self, data):
        for message in self.link.receive(data, int(time.monotonic() * 1e6)):
            if message.kind == "shot":
                self.shots.append(message)
                if self.receipt_shots:
                    self.link.receipt(message)


def test_v2_is_negotiated_with_a_v2_board_and_a_shot_goes_out_in_v2(bridges):
    board = V2Board()
    bridge, requests, events = bridges(board.board)
    wait_until(lambda: bridge.status()["protocol"] == 2)
    board.link.request()
    assert requests.event.wait(WAIT_S)
    assert bridge.send_shot(*SHOT) == 1
    (shot,) = board.shots
    assert shot.version == 2 and (shot.x, shot.y, shot.angle, shot.power) == SHOT
    assert bridge.status()["link"]["agreed"]


def test_a_resent_v2_request_is_one_request_and_a_resent_shot_is_struck_once(bridges):
    board = V2Board()
    bridge, requests, events = bridges(board.board)
    wait_until(lambda: bridge.status()["protocol"] == 2)
    out = board.link.request()
    board.link.send(out)  # the board resends: the same number
    board.link.send(out)
    wait_until(lambda: bridge.link.duplicates == 2)
    assert requests.count == 1
    board.receipt_shots = False  # the board's first receipt is "lost"
    threading.Timer(0.2, lambda: setattr(board, "receipt_shots", True)).start()
    assert bridge.send_shot(*SHOT) >= 2
    assert len(board.shots) == 1 and board.link.duplicates >= 1  # executed once


def test_a_seed_board_is_served_in_v1(bridges):
    def seed_board_answer(data):
        for m in protocol.Parser(protocol.FROM_PC).feed(data):
            if m.kind == "shot":
                board.send(protocol.RECEIPT_BYTES)

    board = FakeBoard(seed_board_answer)
    bridge, requests, events = bridges(board)
    board.send(protocol.REQUEST_BYTES)
    assert requests.event.wait(WAIT_S)
    assert bridge.send_shot(*SHOT) == 1
    assert protocol.encode_shot(*SHOT) in board.sent_by_pc()
    assert bridge.status()["protocol"] == 1


def test_board_error_reports_are_published(bridges):
    board = V2Board()
    bridge, requests, events = bridges(board.board)
    wait_until(lambda: bridge.status()["protocol"] == 2)
    board.link.report_error("bad_shot")
    wait_until(lambda: any(e.get("message") == "error" for e in events))
    assert bridge.status()["link"]["board_error"] == "bad_shot"


def test_a_board_reflashed_to_the_seed_protocol_behind_an_open_port_is_heard(bridges):
    board = V2Board()
    bridge, requests, events = bridges(board.board)
    wait_until(lambda: bridge.status()["protocol"] == 2)
    board.link.request()
    assert requests.event.wait(WAIT_S)
    wait_until(lambda: bridge.status()["link"]["agreed"])
    requests.event.clear()
    board.board.answer = None  # reflashed: a seed board that ignores hellos
    time.sleep(1.1)  # past the request cooldown
    board.board.send(protocol.REQUEST_BYTES)  # dropped (v1 is off) but probed
    wait_until(lambda: bridge.status()["link"]["probes"] == 1)
    time.sleep(0.6)  # the seed board's receipt timeout; the probe went unanswered
    board.board.send(protocol.REQUEST_BYTES)  # its resend
    assert requests.event.wait(WAIT_S) and requests.count == 2
    assert bridge.status()["protocol"] == 1 and bridge.status()["link"]["fallbacks"] == 1
