"""The phone camera page in headless Chromium with a fake video device showing a rendered table
(``--use-file-for-fake-video-capture``): on the capture request of a take-shot it grabs a frame
and POSTs it, and the server plans from that frame and sends the shot to the virtual µC."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import vision

PAGE_WAIT_MS = 20_000
PIPELINE_WAIT_MS = 240_000
FRAME_SIZE = (1280, 960)  # px of the fake camera's video
POSITION_TOLERANCE = 0.01  # m between a ball of the table and the ball found in the frame


def sparse_table():
    balls = np.full((16, 2), np.nan)
    balls[0], balls[2], balls[13], balls[8] = (0.5, 0.46), (1.2, 0.5), (1.4, 0.25), (1.0, 0.72)
    return balls


def write_y4m(path, image_bgr):
    """One-frame YUV4MPEG2 (4:2:0) video; Chromium's fake camera loops it."""
    h, w = image_bgr.shape[:2]
    yuv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2YUV_I420)  # planes Y, U, V one after the other
    with open(path, "wb") as f:
        f.write(f"YUV4MPEG2 W{w} H{h} F30:1 Ip A1:1 C420jpeg\n".encode())
        f.write(b"FRAME\n" + yuv.tobytes())


@pytest.fixture
def fake_video(tmp_path, web_params):
    balls = sparse_table()
    w, h = FRAME_SIZE
    image = vision.render(balls, web_params, seed=5, width=w, height=h)
    path = tmp_path / "table.y4m"
    write_y4m(path, image)
    return path, balls


def test_camera_page_sends_the_frame_the_server_plans_from(live_server, browser_factory,
                                                          fake_video, diagnosis):
    video, balls = fake_video
    base, services = live_server(camera="phone")  # photos come from camera pages only
    services.robot.set_table(balls)
    browser = browser_factory([
        "--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream",
        f"--use-file-for-fake-video-capture={video}",
    ])
    page = browser.new_page()
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(base + "/camera")
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    page.wait_for_selector("#link-video.up", timeout=PAGE_WAIT_MS)  # the preview plays
    page.wait_for_selector("#link-events.up", timeout=PAGE_WAIT_MS)
    assert services.camera.status()["pages"] == 1

    recorded = []
    services.hub.listen(recorded.append)
    services.robot.press("shot")  # the machine's button: 55 → capture request → the page
    try:
        page.wait_for_selector("body[data-sent='1']", timeout=PIPELINE_WAIT_MS)
    except Exception as exc:
        log = page.locator("#camera-log").inner_text()
        raise AssertionError(f"the page sent no frame; page log: {log!r}; server: "
                             f"{diagnosis(services)}") from exc
    page.wait_for_function(
        "() => document.querySelector('#camera-log li')?.textContent.includes('capture')",
        timeout=PAGE_WAIT_MS)

    def outcome():
        done = [e for e in recorded if e["type"] == "timeline"
                and e["timeline"]["outcome"] != "running"]
        return done[-1]["timeline"] if done else None

    deadline_ms = PIPELINE_WAIT_MS
    while outcome() is None and deadline_ms > 0:
        page.wait_for_timeout(200)
        deadline_ms -= 200
    tl = outcome()
    assert tl is not None and tl["outcome"] == "sent", diagnosis(services)
    assert services.camera.status()["frames"] >= 1
    # The plan was made from the page's frame: a ball was found at every ball of the table
    # (which ball is which is the vision stage's own test).
    plan = services.pipeline.last_plan
    found = np.array([b for b in plan["balls"] if b is not None])
    truth = balls[~np.isnan(balls[:, 0])]
    assert len(found) == len(truth)
    gaps = np.linalg.norm(truth[:, None] - found[None], axis=-1).min(axis=1)
    assert gaps.max() < POSITION_TOLERANCE, gaps
    assert errors == []


def test_camera_page_says_what_became_of_an_upload(live_server, browser_factory, tmp_path,
                                                   screenshot):
    base, services = live_server(camera="phone")
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640, 3), 40, np.uint8))  # a photo with no table in it
    page = browser_factory().new_page()  # no camera device: no live preview
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(base + "/camera")
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    page.wait_for_selector("#link-events.up", timeout=PAGE_WAIT_MS)
    assert page.locator("#btn-send").is_disabled()  # nothing to grab a frame from
    page.set_input_files("#file", str(blank))
    page.wait_for_selector("#camera-state[data-outcome='error']", timeout=PAGE_WAIT_MS * 3)
    text = page.locator("#camera-state").inner_text()
    assert text.startswith("last photo not planned") and "vision" in text, text
    screenshot(page, "camera-upload-not-planned")
    assert errors == []
