"""view.html in a real browser: headless Chromium (Debian's /usr/bin/chromium, no browser download) driven by
Playwright, from file:// with the network cut: no console error, and joints() after seek() equal to the CSV row
shown (the last row at or before the time), the jaw tip where Pinocchio puts it."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

sync_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def page_of_plan(tmp_path_factory, default_task_path):
    from suturecli.replay.view import write_view
    from suturecli.workflows.plan_job import execute_plan

    folder = tmp_path_factory.mktemp("browser") / "plan"
    execute_plan(default_task_path, folder, figures=False)
    assert not (folder / "view.html").exists()  # --no-figures skips the page too
    write_view(folder)
    errors: list[str] = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        context = browser.new_context(offline=True)
        context.route("**/*", lambda route: route.continue_() if route.request.url.startswith("file:")
                      else (errors.append(f"network: {route.request.url}"), route.abort()))
        page = context.new_page()
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto((folder / "view.html").as_uri())
        page.wait_for_function("window.sutureView !== undefined", timeout=120_000)
        yield folder, page, errors
        browser.close()


def read_csv(path):
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["t_s"]) for r in rows])
    return t - t[0], np.array([[float(r[f"q{i}"]) for i in range(1, 9)] for r in rows])


def test_page_loads_offline_without_errors(page_of_plan):
    folder, page, errors = page_of_plan
    t, _ = read_csv(folder / "plan.csv")
    assert page.evaluate("sutureView.duration_s") == pytest.approx(t[-1])
    phases = page.evaluate("sutureView.phases")
    assert [p["name"] for p in phases][1:4] == ["insert", "suture", "retract"]
    assert all(p["t0_s"] <= p["t1_s"] for p in phases)
    assert errors == []


def test_joints_after_seek_equal_the_csv(page_of_plan, robot):
    """At times across the log (a phase boundary, between rows, before and past the ends) joints() is the CSV
    row at or before t, exactly; the page's forward kinematics puts the jaw tip where Pinocchio does."""
    import pinocchio as pin

    folder, page, errors = page_of_plan
    t, q = read_csv(folder / "plan.csv")
    phases = page.evaluate("sutureView.phases")
    times = [0.0, phases[2]["t0_s"], 0.37 * t[-1] + 1.3e-4, 0.8 * t[-1], t[-1], t[-1] + 5.0, -1.0]
    data = robot.model.createData()
    fid = robot.model.getFrameId("jaw_tip")
    worst = 0.0
    for ts in times:
        page.evaluate(f"sutureView.seek({float(ts)!r})")
        shown = np.array(page.evaluate("sutureView.joints()"))
        k = int(np.clip(np.searchsorted(t, ts, side="right") - 1, 0, len(t) - 1))
        np.testing.assert_array_equal(shown, q[k])
        worst = max(worst, float(np.max(np.abs(shown - q[k]))))
        pin.framesForwardKinematics(robot.model, data, q[k])
        np.testing.assert_allclose(page.evaluate("sutureView.framePosition('jaw_tip')"),
                                   data.oMf[fid].translation, atol=1e-12)
    assert worst == 0.0
    assert errors == []


def test_screenshot_shows_the_scene(page_of_plan, tmp_path):
    """The canvas is drawn (not blank): the rendered scene has many distinct colours."""
    _, page, errors = page_of_plan
    page.set_viewport_size({"width": 1280, "height": 860})
    page.evaluate("sutureView.seek(sutureView.phases[2].t0_s + 5)")
    page.wait_for_timeout(300)
    shot = tmp_path / "view.png"
    page.screenshot(path=str(shot))
    from matplotlib.image import imread

    pixels = imread(shot)[:, :, :3].reshape(-1, 3)
    assert len(np.unique((pixels * 255).astype(np.uint8), axis=0)) > 200
    assert errors == []
