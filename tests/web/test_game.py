"""The game card of the dashboard in headless Chromium against the real server and virtual
robot: whose turn, the user's controls (new game and who breaks, the robot's group, ball in
hand, end of game), take shot asking for confirmation off the robot's turn, and the ball-in-hand
spot drawn on the table after the robot's plan."""

from __future__ import annotations

from tests.web.test_dashboard import PAGE_WAIT_MS, PIPELINE_WAIT_MS, open_dashboard, sparse_table


def test_game_controls_turn_confirmation_and_ball_in_hand_spot(live_server, browser_factory,
                                                               diagnosis):  # fmt: skip
    base, services = live_server()
    sparse_table(services.robot)
    page, errors = open_dashboard(browser_factory(), base)
    page.wait_for_selector("body[data-game-ready='1']", timeout=PAGE_WAIT_MS)
    turn = page.locator("#game-turn")
    assert "robot's turn" in turn.inner_text()

    page.click("#game-new-opponent")
    page.wait_for_selector("#game-turn[data-turn='opponent']", timeout=PAGE_WAIT_MS)
    assert "your turn" in turn.inner_text()
    # Off the robot's turn take shot asks first; dismissed, nothing is pressed.
    asked = []
    page.once("dialog", lambda d: (asked.append(d.message), d.dismiss()))
    page.click("#game-take-shot")
    page.wait_for_timeout(300)
    assert asked and "your turn" in asked[0].lower()
    assert services.pipeline.timeline is None
    assert services.game.match.turn == "opponent"
    # The dashboard's own take-shot button asks too.
    page.once("dialog", lambda d: (asked.append(d.message), d.dismiss()))
    page.click("#btn-shot")
    page.wait_for_timeout(300)
    assert len(asked) == 2 and services.pipeline.timeline is None

    page.select_option("#game-group", "solids")
    page.wait_for_function("document.getElementById('game-groups').textContent"
                           ".includes('robot: solids')", timeout=PAGE_WAIT_MS)
    page.click("#game-fouled")  # the person fouled: the robot has ball in hand, its turn
    page.wait_for_selector("#game-turn[data-turn='robot']", timeout=PAGE_WAIT_MS)
    assert "ball in hand: robot" in page.locator("#game-in-hand").inner_text()
    page.click("#game-take-shot")
    try:
        page.wait_for_selector("pool-table svg .place-spot", timeout=PIPELINE_WAIT_MS)
    except Exception as exc:
        raise AssertionError(f"no spot drawn; server: {diagnosis(services)}") from exc
    assert "place the cue ball at" in page.locator("#game-in-hand").inner_text()
    spot = services.game.to_json()["place"]
    cx = float(page.locator("pool-table svg .place-spot").get_attribute("cx"))
    assert abs(cx - spot[0]) < 1e-6

    page.click("#game-won")
    page.wait_for_selector("#game-result[data-result='won']", timeout=PAGE_WAIT_MS)
    assert "the robot won" in page.locator("#game-result").inner_text()
    assert "robot 1" in page.locator("#game-score").inner_text()
    page.click("#game-new-robot")
    page.wait_for_selector("#game-result[hidden]", state="attached", timeout=PAGE_WAIT_MS)
    assert "game 2" in turn.inner_text()
    assert errors == []
