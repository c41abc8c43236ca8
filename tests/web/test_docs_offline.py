"""``/docs`` in headless Chromium with every request to another host refused: the API's
documentation still renders, every route with its models."""

from __future__ import annotations

from urllib.parse import urlparse

PAGE_WAIT_MS = 15_000


def test_docs_render_with_the_network_blocked(live_server, browser_factory, screenshot):
    base, _ = live_server(camera="phone")
    page = browser_factory().new_page(viewport={"width": 1400, "height": 900})
    refused = []

    def only_local(route):
        if urlparse(route.request.url).hostname in ("127.0.0.1", "localhost"):
            route.continue_()
        else:
            refused.append(route.request.url)
            route.abort()

    page.route("**/*", only_local)
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(base + "/docs")
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    assert refused == [] and errors == []
    routes = page.locator("section.route")
    assert routes.count() >= 10
    plan = page.locator("section.route[id='post-/api/plan']")
    text = plan.inner_text()
    assert "application/json" in text and "balls" in text and "group" in text  # request
    assert "Plan" in text and "success_probability" in text  # response model, fields
    assert "ErrorOut" in text or "hint" in text
    assert "DESIGN" not in page.locator("body").inner_text()
    screenshot(page, "docs-offline", full_page=True)
