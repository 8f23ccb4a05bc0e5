"""The tuning page in a real browser: Playwright driving Debian's chromium, headless.

The page talks to the server only through the JSON API, so the oracle for what it shows is the
API itself: the test moves a gain slider with the keyboard, then reads the plotted arrays back
from the Plotly graph divs and the metrics panel, and compares them with what ``/api/simulate``
answers for the same gains asked for directly (defaults left out, so the page's defaults are
checked against the server's too).  JSON carries doubles exactly, so the arrays are compared
exactly.  Chromium must be at /usr/bin/chromium (``apt-get install -y chromium``).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from lasalle.web import create_app
from lasalle.web.server import serve_in_thread

CHROMIUM = "/usr/bin/chromium"

# `make test` installs chromium first and sets LASALLE_REQUIRE_BROWSER=1, so there a missing
# browser fails the suite; a bare `pytest` elsewhere skips these tests and says why.
if os.environ.get("LASALLE_REQUIRE_BROWSER") == "1" and not os.path.exists(CHROMIUM):
    raise RuntimeError(f"LASALLE_REQUIRE_BROWSER=1 but Debian's chromium is not at {CHROMIUM}")
pytestmark = pytest.mark.skipif(not os.path.exists(CHROMIUM), reason=f"needs Debian's chromium at {CHROMIUM}")

#: Wait for a page's simulation or certificate [ms]: a loaded 2-core machine, cold SymPy.
WAIT_MS = 60_000


@pytest.fixture(scope="module")
def base_url():
    with serve_in_thread(create_app()) as url:
        yield url


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                              args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"])
        print(f"browser: {CHROMIUM} {b.version}")
        yield b
        b.close()


@pytest.fixture()
def page(browser):
    ctx = browser.new_context(viewport={"width": 1400, "height": 950})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    yield pg
    ctx.close()
    # no script error and no failed load, except 429: a busy slot, which the page retries
    assert [e for e in errors if "status of 429" not in e] == [], errors


def api(base_url: str, path: str, body: dict) -> dict:
    r = httpx.post(base_url + path, json=body, timeout=60)
    assert r.status_code == 200, r.text
    return r.json()


def wait_shown(page, check_js: str) -> None:
    """Wait until the page shows a result whose request satisfies ``check_js`` (on ``b``)."""
    page.wait_for_function(f"() => {{ const a = window.lasalle; const b = a && a.shownBody;"
                           f" return !!b && a.shown === a.seq && ({check_js}); }}", timeout=WAIT_MS)


def plotted(page, div: str) -> dict[str, list]:
    """The y arrays of a Plotly graph div's traces, by trace name, read from the page."""
    data = page.evaluate(f"() => document.getElementById('{div}').data.map(t => [t.name, Array.from(t.x),"
                         f" Array.from(t.y)])")
    return {name: (x, y) for name, x, y in data}


def panel(page) -> dict[str, tuple[list, str]]:
    """The metrics panel's current column: metric -> (values, text shown)."""
    cells = page.evaluate("() => Array.from(document.querySelectorAll('#metrics td[data-which=current]'))"
                          ".map(td => [td.dataset.metric, td.dataset.value, td.textContent])")
    return {m: (json.loads(v), text) for m, v, text in cells}


def assert_page_shows(page, want: dict) -> None:
    for div, names in (("plot-states", ["q1", "q2", "dq1", "dq2"]), ("plot-inputs", ["u1", "u2"]),
                       ("plot-V", ["V"])):
        traces = plotted(page, div)
        for n in names:
            x, y = traces[n]
            assert x == want["t"], n
            assert y == want["series"][n][0], n  # exact: JSON doubles into JS and back
    shown = panel(page)
    for m, values in want["metrics"].items():
        got, text = shown[m]
        assert got == values, m
        v = values[0]
        if v is None:
            assert text == "not settled", m
        else:  # shown to 4 significant digits
            assert math.isclose(float(text), v, rel_tol=5e-4, abs_tol=1e-300), (m, text, v)


def test_slider_plots_metrics_url_round_trip(page, base_url, tmp_path):
    page.goto(base_url + "/?system=two-link")
    wait_shown(page, "b.params.k1 === 1")
    before = api(base_url, "/api/simulate", {"system": "two-link"})
    assert_page_shows(page, before)

    # move the k1 slider ten steps to the right with the keyboard: 1 + 10 x 0.05 = 1.5
    slider = page.locator("#p-k1")
    slider.focus()
    for _ in range(10):
        page.keyboard.press("ArrowRight")
    t0 = time.perf_counter()
    wait_shown(page, "b.params.k1 === 1.5")
    print(f"slider -> plots redrawn in {(time.perf_counter() - t0) * 1e3:.0f} ms (60 ms of it the page's debounce)")
    assert page.input_value("#n-k1") == "1.5"
    after = api(base_url, "/api/simulate", {"system": "two-link", "params": {"k1": 1.5}})
    assert after["series"]["q1"] != before["series"]["q1"]  # the gain matters (premise)
    assert_page_shows(page, after)
    page.wait_for_function("() => window.lasalle.certificate && window.lasalle.certificate.certificate"
                           " && window.lasalle.certificate.certificate.parameters.k1 === 1.5", timeout=WAIT_MS)
    cert = api(base_url, "/api/verify", {"system": "two-link", "params": {"k1": 1.5}})
    assert page.text_content("#verdict") == cert["verdict"] == "proven"

    # the URL holds the setting; loading it reproduces the view
    assert "k1=1.5" in page.url and "system=two-link" in page.url
    with page.expect_download() as dl:
        page.click("#png")
    assert Path(dl.value.path()).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and dl.value.suggested_filename.endswith(".png")
    shot = tmp_path / "lasalle-serve-two-link.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10_000
    print(f"screenshot: {shot}")
    url = page.url
    page.goto("about:blank")
    page.goto(url)
    wait_shown(page, "b.params.k1 === 1.5")
    assert page.input_value("#p-k1") == "1.5" and page.url == url
    assert_page_shows(page, after)


def test_url_sets_vectors_solver_and_pins(page, base_url):
    settings = {"kp": [20.0, 6.0], "q0": [0.5, -1.0]}
    page.goto(base_url + "/?system=two-link&kp=20,6&q0=0.5,-1&solver=rk4&dt=0.005&t_final=12")
    wait_shown(page, "b.solver === 'rk4' && b.params.kp[0] === 20")
    want = api(base_url, "/api/simulate", {"system": "two-link", "params": settings, "solver": "rk4", "dt": 0.005,
                                           "t_final": 12})
    assert_page_shows(page, want)
    assert page.input_value("#n-kp-0") == "20" and page.input_value("#n-q0-1") == "-1"
    assert "solver=rk4" in page.url and "dt=0.005" in page.url and "kp=20%2C6" in page.url

    # pin, change a gain by its number box: the pinned run stays as a dashed trace
    page.click("#pin")
    page.fill("#n-kp-1", "12")
    page.press("#n-kp-1", "Enter")
    wait_shown(page, "b.params.kp[1] === 12")
    traces = plotted(page, "plot-states")
    assert traces["q1 (pinned)"][1] == want["series"]["q1"][0]
    now = api(base_url, "/api/simulate", {"system": "two-link", "params": {**settings, "kp": [20.0, 12.0]},
                                          "solver": "rk4", "dt": 0.005, "t_final": 12})
    assert traces["q1"][1] == now["series"]["q1"][0]
    assert page.get_attribute("#metrics td[data-metric=overshoot][data-which=pinned]", "data-value") == \
        json.dumps(want["metrics"]["overshoot"]).replace(" ", "")

    # the CSV holds the shown runs, current then pinned, every column of the API
    with page.expect_download() as dl:
        page.click("#csv")
    rows = Path(dl.value.path()).read_text().splitlines()
    assert rows[0] == "trace,run,t," + ",".join(now["columns"])
    table = np.array([[float(v) for v in r.split(",")[1:]] for r in rows[1:]])
    T = len(now["t"])
    assert [r.split(",")[0] for r in rows[1:]] == ["current"] * T + ["pinned"] * T
    for res, part in ((now, table[:T]), (want, table[T:])):
        np.testing.assert_array_equal(part[:, 1], res["t"])  # JS prints doubles round-trip exact
        for i, c in enumerate(res["columns"]):
            np.testing.assert_array_equal(part[:, 2 + i], res["series"][c][0], err_msg=c)


def test_rigid_body_frame_follows_the_rotation_matrix(page, base_url):
    page.goto(base_url + "/?system=rigid-body&rho0=0.3,-0.2,0.4&kinematics=mrp")
    wait_shown(page, "b.params.kinematics === 'mrp'")
    want = api(base_url, "/api/simulate", {"system": "rigid-body", "params": {"rho0": [0.3, -0.2, 0.4],
                                                                              "kinematics": "mrp"}})
    R = np.array(want["geometry"]["R"][0])  # (T, 3, 3)
    for frame in (0, 250):
        page.evaluate(f"() => {{ const s = document.getElementById('anim-t'); s.value = {frame};"
                      " s.dispatchEvent(new Event('input')); }")
        axes = page.evaluate("() => document.getElementById('plot-anim').data.map(t => [t.x[1], t.y[1], t.z[1]])")
        # each drawn body axis is a column of R: the body's x, y, z axes in the inertial frame
        np.testing.assert_array_equal(np.array(axes).T, R[frame])
    shown = page.text_content("#anim-time")
    assert shown.startswith("t = ") and math.isclose(float(shown[4:-2]), want["t"][250], rel_tol=5e-4)


def test_gain_map_matches_the_api_and_a_click_loads_its_gains(page, base_url):
    page.goto(base_url + "/?system=two-link")
    wait_shown(page, "b.params.k1 === 1")
    page.fill("#map-n", "3")
    page.click("#map-run")
    page.wait_for_function("() => window.lasalle.map && document.getElementById('plot-map').data", timeout=WAIT_MS)
    m = page.evaluate("() => { const m = window.lasalle.map.res; return [m.x.values, m.y.values]; }")
    xs, ys = m
    assert page.input_value("#map-x") == "k1" and page.input_value("#map-y") == "kp[0]"
    want = api(base_url, "/api/sweep", {"system": "two-link", "x": {"name": "k1", "values": xs},
                                        "y": {"name": "kp", "index": 0, "values": ys}})
    z = page.evaluate("() => document.getElementById('plot-map').data[0].z")
    assert z == want["metrics"]["settling_time"]  # the colour is the selected metric

    # click the cell (x = xs[1], y = ys[2]) where Plotly draws it
    box = page.locator("#plot-map").bounding_box()
    px, py = page.evaluate(f"""() => {{ const L = document.getElementById('plot-map')._fullLayout;
        return [L._size.l + L.xaxis.d2p({xs[1]}), L._size.t + L.yaxis.d2p({ys[2]})]; }}""")
    page.mouse.click(box["x"] + px, box["y"] + py)
    wait_shown(page, f"b.params.k1 === {xs[1]} && b.params.kp[0] === {ys[2]}")
    assert float(page.input_value("#n-k1")) == xs[1] and float(page.input_value("#n-kp-0")) == ys[2]
    now = api(base_url, "/api/simulate", {"system": "two-link", "params": {"k1": xs[1], "kp": [ys[2], 10.0]}})
    assert_page_shows(page, now)
    assert now["metrics"]["settling_time"][0] == pytest.approx(want["metrics"]["settling_time"][2][1], rel=1e-12)
