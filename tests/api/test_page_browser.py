"""The page at / in a real browser: headless Debian Chromium driven by Playwright, against ``planner serve``."""

from __future__ import annotations

import os

import pytest

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]

if not os.path.exists(CHROMIUM):
    pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium; .ci/run does it)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright package is not installed (the test extra has it)")

pytestmark = pytest.mark.browser

FIGURE_SHOWN = (
    "() => { const img = document.getElementById('figure'); return !document.getElementById('figure-box').hidden && img.naturalWidth > 0; }"
)


@pytest.fixture(scope="module")
def page(live_server):
    """One tab on the session's ``live_server`` (tests/conftest.py), kept for the module."""
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            tab = browser.new_page(viewport={"width": 1400, "height": 1000})
            tab.set_default_timeout(60_000)
            tab.goto(f"{live_server.base_url}/")
            yield tab
        finally:
            browser.close()


def test_pick_a_problem_plan_and_see_the_figure_and_duration(page):
    page.click("button[data-name='seed-001-spline-scaled']")
    page.wait_for_function("() => document.getElementById('editor').value.includes('\"apply\"')")
    page.click("#plan-button")
    page.wait_for_function(FIGURE_SHOWN)
    assert page.text_content("#duration") == "3.69734 s"
    assert page.text_content("#scaling-factor") == "1.2324"
    assert "7/7 reproduced" in page.text_content("#expected")
    assert page.evaluate("document.getElementById('figure').naturalWidth") >= 800


def test_min_time_button_shows_the_method_table(page):
    page.click("button[data-name='min-time-seed-003']")
    page.wait_for_function("() => document.getElementById('problem-title').textContent.includes('seed 003')")
    page.click("#min-time-button")
    page.wait_for_selector("#method-table")
    page.wait_for_function(FIGURE_SHOWN)
    rows = page.eval_on_selector_all("#method-table tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))")
    durations = {row[0]: row[2] for row in rows[1:]}
    assert durations["uniform_scaling"] == "2.4028" and durations["ruckig"] == "2.0111"
    assert page.text_content("#fastest") == "ruckig"


def test_api_errors_are_shown(page):
    page.fill("#editor", '{"method": "cubic_spline", "times": [0, 0], "positions": [0, 1]}')
    page.click("#plan-button")
    page.wait_for_selector("#errors:not([hidden])")
    text = page.text_content("#errors")
    assert "HTTP 422" in text and "times must be strictly increasing: times[1]=0.0 <= times[0]=0.0" in text


def test_a_task_problem_is_posted_to_its_endpoint_and_drawn_as_a_task_plot(page):
    """Issue 23 item 19: panda-task-line names /v1/task-plan; the page posted every body to /v1/plan (422 "method
    'task_plan' is not a method"). Now Plan posts it to /v1/task-plan and draws /v1/task-plan/plot."""
    posted = []
    page.on("request", lambda request: posted.append(request.url.split("/", 3)[3]) if request.method == "POST" else None)
    page.click("button[data-name='panda-task-line']")
    page.wait_for_function("() => document.getElementById('problem-source').textContent.endsWith('/v1/task-plan')")
    page.click("#plan-button")
    page.wait_for_function(FIGURE_SHOWN)
    assert posted == ["v1/task-plan", "v1/task-plan/plot?format=png"]
    assert page.is_hidden("#errors")
    assert page.text_content("#robot") == "panda (7 joints)" and page.text_content("#duration") == "2 s"
    assert page.text_content("#limits-state") == "satisfied"
    assert "8/8 reproduced" in page.text_content("#expected")  # the problem file's expected values, checked by the page
    rows = page.eval_on_selector_all("#joint-peaks tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))")
    assert [row[0] for row in rows[1:]] == [f"panda_joint{j}" for j in range(1, 8)]
    assert page.evaluate("document.getElementById('figure').naturalWidth") >= 800


def test_min_time_of_a_task_problem_shows_the_methods_along_its_path(page):
    page.click("button[data-name='seed-003-rp-line-through-singularity']")
    page.wait_for_function("() => document.getElementById('problem-source').textContent.endsWith('/v1/task-plan')")
    page.click("#min-time-button")
    page.wait_for_selector("#method-table")
    rows = page.eval_on_selector_all("#method-table tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))")
    assert {row[0]: row[1] for row in rows[1:]}["toppra"] == "ok"
    assert page.is_hidden("#errors") and page.is_hidden("#figure-box")
