"""`mocha-torch explore` on CPU: a tiny searched cheetah run, its page opened in headless Chromium
(Debian's /usr/bin/chromium through Playwright), offline, its views linked, its MJCF loadable."""

import base64
import contextlib
import csv
import io
import json
import shutil
import threading
import urllib.request
from pathlib import Path

import mujoco
import pytest
from test_search_end_to_end import CONSTRAINTS, GENERALIST_TINY, PARETO_TINY

from mocha_torch.cli import main

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def run_dir(kept_run_dir, tmp_path_factory):
    """A copy of the tiny run of two kept iterations (conftest.py), searched by pareto and generalist."""
    path = tmp_path_factory.mktemp("explore") / "run"
    shutil.copytree(kept_run_dir, path)
    main(["pareto", str(path), *PARETO_TINY])
    main(["generalist", str(path), *GENERALIST_TINY])
    return path


@pytest.fixture(scope="module")
def built(run_dir, tmp_path_factory):
    """The page of `run_dir`, with pictures, and what building it printed."""
    out, printed = tmp_path_factory.mktemp("page") / "explorer.html", io.StringIO()
    with contextlib.redirect_stdout(printed):
        main(["explore", str(run_dir), "-o", str(out)])
    return out, printed.getvalue()


@pytest.fixture(scope="module")
def page_file(built):
    return built[0]


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} is missing: the explorer's tests open the page in Debian's chromium; "
                    f"install it with apt-get install -y chromium (.ci/run does)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


def open_page(browser, url: str):
    """The page at `url`, with the page errors and requests it makes recorded."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.errors, page.requests = [], []
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.on("request", lambda r: page.requests.append(r.url))
    page.goto(url)
    page.wait_for_function("window.explorer !== undefined")
    return page


def front_entries(run_dir) -> list[dict]:
    return json.loads((run_dir / "pareto" / "front.json").read_text())["front"]


def plotted(page, div: str) -> dict[str, int]:
    """Points per set plotted in a plotly div (its traces' `meta`)."""
    return page.evaluate(f"Object.fromEntries(document.getElementById('{div}').data.map(t => [t.meta, t.x.length]))")


def selection_after(page, before: str) -> str:
    """The selection line once it no longer starts with `before` (plotly reports a drag a little later)."""
    page.wait_for_function(f"!document.getElementById('selection-count').textContent.startsWith({before!r})")
    return page.inner_text("#selection-count")


def double_click_clears(page, x: float, y: float, tries: int = 3) -> bool:
    """A double-click at (x, y) clears the selection. Plotly takes two clicks as one double-click
    only within 300 ms of its own clock; on a loaded machine the browser may see them further
    apart, so the double-click is tried again (a selection that never clears still fails)."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    for _ in range(tries):
        page.mouse.dblclick(x, y)
        try:
            page.wait_for_function("document.getElementById('selection-count').textContent.startsWith('no selection')",
                                   timeout=5000)
            return True
        except PlaywrightTimeout:
            pass
    return False


def assert_panel_shows(page, entry: dict, links) -> None:
    scales = page.eval_on_selector_all("#detail td.scale", "cells => cells.map(c => c.textContent)")
    assert scales == [f"{entry[f'scale_{n}']:.3f}" for n in links]
    href = page.get_attribute("#mjcf-link", "href")
    assert href.startswith("data:application/xml;base64,")
    model = mujoco.MjModel.from_xml_string(base64.b64decode(href.split(",", 1)[1]).decode())
    assert model.nu == len(links)


def test_a_run_without_a_search_is_refused_and_nothing_written(run_dir, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(run_dir / "config.json", bare)
    with pytest.raises(SystemExit) as e:
        main(["explore", str(bare)])
    assert f"mocha-torch pareto {bare}" in str(e.value.code) and "Nothing was written" in str(e.value.code)
    assert list(bare.iterdir()) == [bare / "config.json"]


def test_building_prints_progress_and_inlines_every_script(built):
    out, printed = built
    assert f"wrote {out}" in printed and "pictures: rendering" in printed
    text = out.read_text()
    assert "<script src" not in text and "<link" not in text


def test_page_in_chromium_offline_linked_and_clickable(browser, page_file, run_dir, tmp_path):
    page = open_page(browser, page_file.as_uri())
    data = page.evaluate("window.explorer.data")
    links = data["links"]
    entries = front_entries(run_dir)
    assert plotted(page, "front") == {"front": len(entries)}  # 3-D front of the cheetah
    assert all(plotted(page, f"slice-{k}") == {"front": len(entries)} for k in range(3))
    assert page.eval_on_selector_all("#table-body tr", "rows => rows.length") == len(entries)
    # dispatch a click on the 3-D front: entry 1's design in the panel
    page.evaluate("document.getElementById('front').emit('plotly_click', {points: [{customdata: 1}]})")
    assert_panel_shows(page, entries[1], links)
    assert page.locator("#detail img.still").count() == 1 or "rendering is unavailable" in page.inner_text("#detail")
    # a click on the table's last row
    page.click(f"#table-body tr[data-id='{len(entries) - 1}']")
    assert_panel_shows(page, entries[-1], links)
    # a box selection in a 2-D slice highlights the same entries in the table and the parallel coordinates
    page.evaluate("document.getElementById('slice-0').emit('plotly_selected', {points: [{customdata: 0}, "
                  "{customdata: 2}]})")
    assert page.eval_on_selector_all("#table-body tr.sel", "rows => rows.map(r => r.dataset.id)") == ["0", "2"]
    colors = page.evaluate("document.getElementById('parcoords').data[0].line.color")
    assert [i for i, c in enumerate(colors) if c > 0] == [0, 2]
    # with the mouse: a box in a slice selects, a double-click clears, a brush on an axis selects
    page.locator("#slice-0").scroll_into_view_if_needed()
    box = page.locator("#slice-0 .nsewdrag").first.bounding_box()
    page.mouse.move(box["x"] + 8, box["y"] + 8)  # inside the corner handles, outside the axes' padding
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] - 8, box["y"] + box["height"] - 8, steps=5)
    page.mouse.up()
    assert selection_after(page, "2 selected") == f"{len(entries)} selected"
    assert double_click_clears(page, box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.locator("#parcoords").scroll_into_view_if_needed()
    axis = page.locator("#parcoords .axis-brush").first.bounding_box()  # the first link's scale
    page.mouse.move(axis["x"] + axis["width"] / 2, axis["y"] + 0.05 * axis["height"])
    page.mouse.down()
    page.mouse.move(axis["x"] + axis["width"] / 2, axis["y"] + 0.95 * axis["height"], steps=5)
    page.mouse.up()
    selection_after(page, "no selection")
    brushed = page.evaluate("document.getElementById('parcoords').data[0].dimensions[0].constraintrange")
    low, high = brushed[0] if isinstance(brushed[0], list) else brushed  # one range: [lo, hi]
    inside = [str(i) for i, e in enumerate(entries) if low <= e[f"scale_{links[0]}"] <= high]
    assert inside and page.eval_on_selector_all("#table-body tr.sel", "rows => rows.map(r => r.dataset.id)") == inside
    # the archive front toggle adds archive_front.csv's points
    page.check("#show-archive")
    archive = list(csv.DictReader(open(run_dir / "pareto" / "archive_front.csv")))
    assert plotted(page, "front") == {"front": len(entries), "archive": len(archive)}
    page.check("#show-random")  # and random search's, from random_front.csv
    random = list(csv.DictReader(open(run_dir / "pareto" / "random_front.csv")))
    assert plotted(page, "front") == {"front": len(entries), "archive": len(archive), "random": len(random)}
    # the generalist's designs and the training curves
    page.click("#generalist tr[data-gen='0']")
    assert "generalist" in page.inner_text("#detail h3")
    assert page.evaluate("document.getElementById('curve-reward').data.length") == 3
    page.screenshot(path=str(tmp_path / "explorer.png"))
    assert (tmp_path / "explorer.png").stat().st_size < 300_000
    assert page.errors == []
    assert [u for u in page.requests if not u.startswith("data:")] == [page_file.as_uri()]


def test_serve_rebuilds_the_page_on_each_request(run_dir, tmp_path):
    from mocha_torch.explorer.serve import make_server

    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("checkpoint*.pt", "generalist"))
    server = make_server(copy, port=0, pictures=False)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_port}/"
    try:
        first = urllib.request.urlopen(url).read().decode()
        assert 'id="explorer-data"' in first and '"generalist":null' in first
        shutil.copytree(run_dir / "generalist", copy / "generalist")  # a search finished after the page was served
        assert '"generalist":null' not in urllib.request.urlopen(url).read().decode()
    finally:
        server.shutdown()
        server.server_close()


def test_a_constrained_search_shows_each_constraints_value(browser, constrained_run_dir, tmp_path):
    """A point's panel lists every --constraint of the search with its value g (g <= 0: it holds)."""
    run, _ = constrained_run_dir  # conftest.py: searched with PARETO_TINY under CONSTRAINTS
    main(["explore", str(run), "--no-pictures", "-o", str(tmp_path / "page.html")])
    page = open_page(browser, (tmp_path / "page.html").as_uri())
    page.click("#table-body tr[data-id='0']")
    rows = page.eval_on_selector_all("#constraints tr", "rows => rows.slice(1).map(r => r.cells[0].textContent)")
    values = page.eval_on_selector_all("#constraints td.constraint", "cells => cells.map(c => c.textContent)")
    entry = front_entries(run)[0]
    assert rows == CONSTRAINTS
    assert values == [f"{entry[f'constraint_{i}']:.4f} \u2713" for i in range(len(CONSTRAINTS))]
    assert not page.errors
