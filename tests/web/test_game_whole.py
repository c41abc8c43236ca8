"""A whole game of 8-ball in headless Chromium: the robot (the virtual robot, through the
dashboard's game card and the server's pipeline) against a scripted person whose shots are
simulated between the robot's turns and put on the virtual table by a test-only helper.

The person breaks, then plays the straight-in baseline (``physics.selfplay.baseline_shot``); on
the first shot after the break they deliberately scratch (a stroke the simulator finds that
drops the cue ball), so the robot's photo shows no cue ball: ball in hand, its spot drawn on
the dashboard and on the phone camera page, the cue ball put down within the tolerance and
confirmed by the next photo. Off the robot's turn the dashboard says so, and the person's take
shot asks for confirmation. A referee match with full knowledge of every shot runs beside the
game; after every robot stroke the keeper's turn must be the referee's, at the end its groups
and result, and the dashboard shows them.

The camera's photo is the virtual table rendered small, and vision is replaced by the table's
truth: vision's accuracy is ``bench vision``'s, and a misread ball would make the keeper and the
referee disagree for a reason that is not the game's."""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

import physics
import vision
from physics import layouts, noise, selfplay, table_state
from physics.match import Match, Outcome
from tests.web.test_dashboard import PAGE_WAIT_MS, PIPELINE_WAIT_MS, open_dashboard

PHOTO_SIZE = (320, 240)  # px of the test's photos (nothing reads them: vision is the truth)
PLACE_ERROR = 0.005  # m: the person puts the cue ball this far from the spot (tolerance 2 cm)
MAX_ROBOT_TURNS = 40  # robot presses before the game counts as not ending (a failure)
RUN_WAIT = PIPELINE_WAIT_MS / 1000  # s for one run of the pipeline (the first compiles)
STROKE_WAIT = 60.0  # s for the machine to play a shot sent to it
# s the machine stays settled before a press: a press 0.4 s after a stroke's "idle" was once
# receipted by the PC's link as a duplicate and never delivered (a link issue, not the game's)
SETTLE = 1.0
SCRATCH_ANGLES = 72  # directions the scripted person tries for the deliberate scratch


def true_camera(services):
    """The virtual table as the camera's photo, the table's truth as vision's answer."""
    robot, params = services.robot, services.params

    def photo() -> bytes:
        image = vision.render(robot.balls.copy(), params, seed=1, width=PHOTO_SIZE[0],
                              height=PHOTO_SIZE[1])  # fmt: skip
        return cv2.imencode(".jpg", image)[1].tobytes()

    def detect(image):
        balls = robot.balls.copy()
        found = {"balls": table_state.to_json(balls), "confidence": [1.0] * 16, "warnings": [],
                 "corners": None, "low_confidence": 0.0}  # fmt: skip
        return balls, found, cv2.imencode(".jpg", image)[1].tobytes()

    services.camera.source = photo
    services.vision.detect = detect


def lay(robot, balls, detail: str) -> None:
    """The person's shot done: the virtual table as it left it (the cue ball NaN when it went
    in), shown on the dashboard as the robot's own strokes are."""
    with robot._lock:
        robot.balls = np.array(balls, float)
    robot.hub.publish("table", balls=table_state.to_json(balls), detail=detail, pocketed=[],
                      foul=False, game=robot.game_json())  # fmt: skip


class Person:
    """The scripted person: their shots simulated on the true table, judged by the referee."""

    def __init__(self, services, referee: Match, rng):
        self.robot, self.params, self.referee, self.rng = services.robot, services.params, \
            referee, rng  # fmt: skip
        self.scratched = False

    def play(self, angle: float, speed: float, exact: bool = False) -> None:
        balls = self.robot.balls.copy()
        if not exact:
            angle, speed = noise.executed(angle, speed, self.params.noise, self.rng)
        out = physics.simulate(balls, np.atleast_1d(angle), np.atleast_1d(speed), self.params)
        turn = self.referee.shot("opponent", balls, Outcome.of(out), self.params)
        after = np.asarray(out.final[0]).copy()
        if turn.get("respot"):  # the eight on the break goes back on the foot spot
            after = layouts.respot(after, 8, layouts.foot_spot(self.params), self.params)
        lay(self.robot, after, f"person: {turn['reason']}, pocketed {turn['pocketed']}")

    def break_rack(self) -> None:
        balls = layouts.rack(self.params, self.rng)
        lay(self.robot, balls, "table laid out: racked")
        apex = layouts.foot_spot(self.params)
        self.play(math.atan2(apex[1] - balls[0, 1], apex[0] - balls[0, 0]),
                  self.params.power_speed(3))  # fmt: skip

    def scratch(self) -> bool:
        """Play a stroke that drops the cue ball (found by simulating many); False if none."""
        balls = self.robot.balls.copy()
        angles = np.linspace(0, 2 * np.pi, SCRATCH_ANGLES, endpoint=False)
        for power in (3, 2):
            speeds = np.full(SCRATCH_ANGLES, self.params.power_speed(power))
            out = physics.simulate(balls, angles, speeds, self.params)
            drops = np.flatnonzero((np.asarray(out.pocket)[:, 0] >= 0)
                                   & (np.asarray(out.pocket)[:, 8] < 0))  # fmt: skip
            if len(drops):
                self.play(float(angles[drops[0]]), float(speeds[0]), exact=True)
                return True
        return False

    def visit(self) -> None:
        """The person's shots until their turn ends (or the game)."""
        while self.referee.turn == "opponent" and not self.referee.over:
            if not self.scratched and self.referee.broken:
                assert self.scratch(), "no stroke on this table drops the cue ball"
                self.scratched = True
                continue
            balls = self.robot.balls.copy()
            shot = selfplay.baseline_shot(balls, self.referee.group_of("opponent"), self.params)
            if shot is None:  # no shot: the person fouls, the robot has ball in hand
                self.referee.ball_in_hand_to("robot")
                return
            self.play(shot[0], self.params.power_speed(shot[1]))


def wait_until(predicate, timeout: float, what: str, why=lambda: "") -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"{what}; {why()}"
        time.sleep(0.05)


def test_a_whole_game_against_a_scripted_person(live_server, browser_factory, diagnosis):
    base, services = live_server(seed=4)
    true_camera(services)
    robot, params, keeper = services.robot, services.params, services.game
    referee = Match(rules=params.planner.game, breaker="opponent")
    strokes = []

    def played(what, before, out, after):  # the robot's strokes, told to the referee too
        keeper.played(what, before, out, after)
        if what == "shot" and not referee.over:
            strokes.append(referee.shot("robot", before, Outcome.of(out), params))

    robot.on_played = played
    person = Person(services, referee, np.random.default_rng(11))
    browser = browser_factory()
    page, errors = open_dashboard(browser, base)
    page.wait_for_selector("body[data-game-ready='1']", timeout=PAGE_WAIT_MS)
    phone = browser.new_page(viewport={"width": 390, "height": 844})
    phone.goto(base + "/camera")
    phone.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    dialogs: list[str] = []
    page.on("dialog", lambda d: (dialogs.append(d.message), d.accept()))

    def why() -> str:
        return f"keeper {keeper.to_json()}; referee {referee.to_json()}; {diagnosis(services)}"

    def shows_turn(player: str) -> None:
        # the marker and the words at one moment (read apart, a turn that passed on between
        # the two reads on a loaded machine showed the next turn's words)
        words = "robot's turn" if player == "robot" else "your turn"
        page.wait_for_function(
            "([p, w]) => { const e = document.getElementById('game-turn');"
            " return e && e.dataset.turn === p && e.textContent.includes(w); }",
            arg=[player, words], timeout=PAGE_WAIT_MS)

    def run_once() -> str:
        """Press the game's take shot; the outcome of the pipeline's run it starts."""
        for _ in range(2):  # settled, and still so a moment later (see SETTLE)
            wait_until(lambda: robot.state in ("idle", "error", "awaiting_shot")
                       and services.pipeline.idle, STROKE_WAIT, "the machine did not settle",
                       why)  # fmt: skip
            time.sleep(SETTLE)
        last = services.pipeline.timeline.run if services.pipeline.timeline else None
        page.click("#game-take-shot")
        wait_until(lambda: (services.pipeline.timeline is not None
                            and services.pipeline.timeline.run != last
                            and services.pipeline.timeline.outcome != "running"),
                   RUN_WAIT, "the take-shot press ran no pipeline", why)  # fmt: skip
        return services.pipeline.timeline.outcome

    page.click("#game-new-opponent")
    shows_turn("opponent")
    person.break_rack()
    spots = 0
    for _ in range(MAX_ROBOT_TURNS):
        if referee.over:
            break
        if referee.turn == "opponent":
            person.visit()
            if referee.turn == "opponent" and not referee.over:
                continue
            cue_seen = not np.isnan(robot.balls[0, 0])
            if referee.ball_in_hand == "robot" and cue_seen:  # a foul the photo cannot show
                page.click("#game-fouled")
                shows_turn("robot")
        # The person hands over with take shot: off the robot's turn it asks first.
        asked, count = len(dialogs), len(strokes)
        off_turn = keeper.match.turn != "robot"
        outcome = run_once()
        assert len(dialogs) == asked + off_turn, (dialogs, off_turn)
        if off_turn:
            assert "your turn" in dialogs[-1].lower()
        if referee.over:  # the person's eight: the robot's photo shows it, the game ends
            assert outcome == "error" and keeper.match.over, (outcome, why())
            break
        if outcome == "place":
            spot = keeper.to_json()["place"]
            assert referee.ball_in_hand == "robot", why()
            ring = page.locator("pool-table svg .place-spot")
            ring.wait_for(timeout=PAGE_WAIT_MS)
            assert abs(float(ring.get_attribute("cx")) - spot[0]) < 1e-6
            phone.wait_for_selector("#place-table svg .place-spot", timeout=PAGE_WAIT_MS)
            assert "ball in hand" in phone.locator("#place-text").inner_text()
            if referee.kitchen:
                assert spot[0] <= params.table.length / 4
            spots += 1
            balls = robot.balls.copy()
            balls[0] = np.nan
            balls[0] = layouts.free_spot(balls, np.array(spot) + [PLACE_ERROR, 0.0], params)
            lay(robot, balls, "person: the cue ball put on the spot")
            outcome = run_once()
            turns = keeper.history_json()["turns"]
            assert turns[-1]["placement"]["confirmed"], turns[-1]
            page.wait_for_selector("pool-table svg .place-spot", state="detached",
                                   timeout=PAGE_WAIT_MS)  # fmt: skip
        assert outcome in ("sent", "no_shot"), (outcome, why())
        if outcome == "no_shot":  # the robot found no shot: the person has ball in hand
            referee.ball_in_hand_to("opponent")
            page.click("#game-turn-opponent")
            continue
        wait_until(lambda n=count: len(strokes) > n, STROKE_WAIT, "the shot was not played", why)
        assert keeper.match.turn == referee.turn or referee.over, why()
        if not referee.over:
            shows_turn(referee.turn)
    assert referee.over, f"the game did not end in {MAX_ROBOT_TURNS} robot turns; {why()}"
    assert person.scratched and spots >= 1, "no foul with ball in hand in the game"
    page.wait_for_selector(f"#game-result[data-result='{referee.result}']", timeout=PAGE_WAIT_MS)
    assert f"the robot {referee.result}" in page.locator("#game-result").inner_text()
    assert keeper.match.result == referee.result and keeper.match.group == referee.group, why()
    assert referee.group in page.locator("#game-groups").inner_text()
    score = page.locator("#game-score").inner_text()
    assert ("robot 1" if referee.result == "won" else "you 1") in score, score
    assert errors == []
