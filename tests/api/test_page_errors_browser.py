"""What a new user sees in a real browser (issue 12): the page's error messages and head, the icon, and the
caps table of /docs and /redoc. Headless Debian Chromium driven by Playwright, against ``planner serve``."""

from __future__ import annotations

import os

import pytest

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]

if not os.path.exists(CHROMIUM):
    pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium; .ci/run does it)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright package is not installed (the test extra has it)")

pytestmark = pytest.mark.browser

DEFAULT_TITLE = "Pick a problem, or write a body"


@pytest.fixture(scope="module")
def live(live_server):
    """The session's ``live_server`` (tests/conftest.py): these tests only read pages and post bodies."""
    return live_server


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.fixture()
def page(live, browser):
    tab = browser.new_page(viewport={"width": 1400, "height": 1000})
    tab.set_default_timeout(60_000)
    tab.goto(f"{live.base_url}/")
    tab.wait_for_selector("button[data-name='seed-001-spline-scaled']")
    yield tab
    tab.close()


def test_broken_json_in_the_editor_says_so_with_the_parser_message(page):
    page.fill("#editor", '{"method": "cubic_spline", "times": [0, 1')
    page.click("#plan-button")
    page.wait_for_selector("#errors:not([hidden])")
    text = page.text_content("#errors")
    reference = page.evaluate("() => { try { JSON.parse(document.getElementById('editor').value) } catch (e) { return e.message } }")
    assert text == f"the body is not valid JSON: {reference}"
    assert "HTTP" not in text


def test_a_body_that_is_not_an_object_says_so(page):
    page.fill("#editor", "[1, 2]")
    page.click("#min-time-button")
    page.wait_for_selector("#errors:not([hidden])")
    assert page.text_content("#errors").startswith("the body must be a JSON object")


def test_an_error_for_another_body_clears_the_previous_problems_title(page):
    page.click("button[data-name='seed-001-spline-scaled']")
    page.wait_for_function(f"() => document.getElementById('problem-title').textContent !== {DEFAULT_TITLE!r}")
    assert page.get_attribute("button[data-name='seed-001-spline-scaled']", "aria-current") == "true"
    page.fill("#editor", '{"method": "cubic_spline", "times": [0, 0], "positions": [0, 1]}')
    page.click("#plan-button")
    page.wait_for_selector("#errors:not([hidden])")
    assert "HTTP 422" in page.text_content("#errors")
    assert page.text_content("#problem-title") == DEFAULT_TITLE
    assert page.text_content("#problem-source") == "" and page.text_content("#problem-description") == ""
    assert page.get_attribute("button[data-name='seed-001-spline-scaled']", "aria-current") == "false"


def test_a_problems_own_error_keeps_its_title(page):
    """The head names the problem whose body is in the editor: an error of that very body keeps it."""
    page.click("button[data-name='seed-001-spline-scaled']")
    page.wait_for_function(f"() => document.getElementById('problem-title').textContent !== {DEFAULT_TITLE!r}")
    title = page.text_content("#problem-title")
    page.route(
        "**/v1/plan",
        lambda route: route.fulfill(
            status=503, content_type="application/json", body='{"detail": [{"loc": [], "msg": "queue full", "type": "busy"}]}'
        ),
    )
    page.click("#plan-button")
    page.wait_for_selector("#errors:not([hidden])")
    assert page.text_content("#errors") == "HTTP 503\nbody: queue full"
    assert page.text_content("#problem-title") == title


def test_the_page_has_an_icon(live, page):
    href = page.get_attribute("link[rel='icon']", "href")
    assert href == "/favicon.ico"
    size = page.evaluate(
        """async (href) => {
        const blob = await (await fetch(href)).blob();
        const bitmap = await createImageBitmap(blob);
        return [bitmap.width, bitmap.height];
    }""",
        href,
    )
    assert size[0] >= 16 and size[0] == size[1]


# --- the caps table in the API docs ---

LINE_BREAKS = """(selector) => [...document.querySelectorAll(selector)].map((cell) => {
    // the characters after which the rendered text of the cell moves to a new line
    const walker = document.createTreeWalker(cell, NodeFilter.SHOW_TEXT);
    const chars = [];
    for (let node = walker.nextNode(); node; node = walker.nextNode()) {
        for (let i = 0; i < node.length; i++) {
            const range = document.createRange();
            range.setStart(node, i); range.setEnd(node, i + 1);
            const rect = range.getBoundingClientRect();
            if (rect.width > 0) chars.push([node.data[i], Math.round(rect.top)]);
        }
    }
    const breaks = [];
    for (let i = 1; i < chars.length; i++) if (chars[i][1] > chars[i - 1][1] + 2) breaks.push(chars[i - 1][0]);
    return [chars.map((c) => c[0]).join(""), breaks];
})"""


ROWS = "(selector) => [...document.querySelectorAll(selector + ' tr')].filter((r) => r.cells.length === 3 && r.cells[0].tagName === 'TD')"
GAPS = f"""(selector) => ({ROWS})(selector).map((r) => {{
    // px between the last visible character of the value and the first of the meaning
    const glyphs = (cell) => {{
        const out = [];
        const walker = document.createTreeWalker(cell, NodeFilter.SHOW_TEXT);
        for (let node = walker.nextNode(); node; node = walker.nextNode()) {{
            for (let i = 0; i < node.length; i++) {{
                if (/\\s/.test(node.data[i])) continue;
                const range = document.createRange(); range.setStart(node, i); range.setEnd(node, i + 1);
                out.push(range.getBoundingClientRect());
            }}
        }}
        return out;
    }};
    const value = glyphs(r.cells[1]), meaning = glyphs(r.cells[2]);
    return meaning[0].left - value[value.length - 1].right;
}})"""


def _caps_table(tab, url: str, table: str) -> list[tuple]:
    """[((env text, its line-break characters), (value text, its line-break characters), gap px)] of the rendered table."""
    tab.goto(url)
    tab.wait_for_function(f"(selector) => ({ROWS})(selector).some((r) => r.cells[0].textContent.startsWith('PLANNER_MAX_BODY_BYTES'))", arg=table)
    env = tab.evaluate(LINE_BREAKS, f"{table} tr > td:nth-child(1)")
    value = tab.evaluate(LINE_BREAKS, f"{table} tr > td:nth-child(2)")
    return list(zip(env, value, tab.evaluate(GAPS, table)))


@pytest.mark.parametrize(
    "path, table", [("/docs", ".info__description table:last-of-type"), ("/redoc", ".api-info table:last-of-type")]
)  # the caps (the families come first)
@pytest.mark.parametrize("width", [1400, 1000])
def test_the_caps_table_keeps_names_and_values_whole(live, browser, path, table, width):
    """Env names wrap only after an underscore, values never wrap, and no value touches the next column."""
    import httpx

    expected = {row["env"]: row["value"] for row in httpx.get(f"{live.base_url}/v1/limits").json()}
    tab = browser.new_page(viewport={"width": width, "height": 1200})
    try:
        rows = _caps_table(tab, f"{live.base_url}{path}", table)
    finally:
        tab.close()
    shown = {env_text: (value_text, env_breaks, value_breaks, gap) for (env_text, env_breaks), (value_text, value_breaks), gap in rows}
    assert set(shown) == set(expected)
    for env, (value_text, env_breaks, value_breaks, gap) in shown.items():
        assert float(value_text) == pytest.approx(expected[env], rel=1e-6), env
        assert all(c == "_" for c in env_breaks), (env, env_breaks)  # a name breaks only after "_"
        assert value_breaks == [], (env, value_text)
        assert gap >= 4, (env, value_text, gap)  # px between the value and the meaning
