"""The interactive view: a self-contained plotly page that headless
Chromium renders. CI installs Chromium (.ci/run); the test skips only where no Chromium
binary exists at all."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

_BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _chromium() -> str | None:
    for name in _BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def _headless(browser, tmp_path, *args) -> subprocess.CompletedProcess:
    profile = tmp_path / "profile"
    profile.mkdir(exist_ok=True)
    cmd = [browser, "--headless", "--disable-gpu", "--no-sandbox",
           "--enable-unsafe-swiftshader", "--hide-scrollbars", f"--user-data-dir={profile}",
           "--virtual-time-budget=8000", "--window-size=1200,800", *args]
    env = {**os.environ, "HOME": str(tmp_path)}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=env,
                          check=False)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    from planner.simulate import main

    folder = tmp_path_factory.mktemp("html")
    path = folder / "view.html"
    assert main(["--n", "6", "--trials", "1", "--algorithm", "planned-hex", "--html",
                 str(path)]) == 0
    return path


def test_page_is_self_contained_with_an_animation(page):
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=", text)  # plotly.js inlined, no network
    assert "Plotly.newPlot" in text and "addFrames" in text  # frames and their slider
    assert '"sliders"' in text and '"updatemenus"' in text
    assert "threat track" in text and "coverage disks" in text and "UAV 5" in text
    assert page.stat().st_size < 8_000_000


def test_solve_simulate_html_writes_the_page(tmp_path, capsys):
    from planner.solve import main

    path = tmp_path / "solve.html"
    assert main(["--n", "4", "--method", "hex", "--simulate", "--trials", "1", "--html",
                 str(path)]) == 0
    assert "Plotly.newPlot" in path.read_text(encoding="utf-8")
    capsys.readouterr()
    assert main(["--n", "4", "--method", "hex", "--html", str(tmp_path / "x.html")]) == 2
    assert "--html" in capsys.readouterr().err


def test_frames_are_subsampled_and_end_on_the_arrival():
    from planner.export.html import run_figure
    from planner.model.scenario import Scenario
    from planner.simulate import simulate

    sc = Scenario()
    result, _ = simulate(sc, "planned-hex", 5, 1, 0, record=True)
    fig = run_figure(result, max_frames=40)
    assert len(fig.frames) <= 40
    assert float(fig.frames[-1].name) == pytest.approx(sc.arrive_steps * sc.dt, abs=0.05)
    threat = fig.frames[-1].data[1]
    np.testing.assert_allclose([threat.x[0], threat.y[0], threat.z[0]], sc.t1, atol=1e-6)


def test_headless_chromium_renders_the_page(page, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("no Chromium binary on PATH (.ci/run installs one; "
                    f"looked for {', '.join(_BROWSERS)})")
    dom = _headless(browser, tmp_path, "--dump-dom", page.as_uri())
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert "js-plotly-plot" in dom.stdout  # plotly built its graph div
    assert 'class="main-svg"' in dom.stdout and "<canvas" in dom.stdout  # SVG and WebGL
    assert "slider" in dom.stdout

    shot = tmp_path / "shot.png"
    res = _headless(browser, tmp_path, f"--screenshot={shot}", page.as_uri())
    assert res.returncode == 0 and shot.is_file(), res.stderr[-2000:]
    import matplotlib.image as mpimg

    img = mpimg.imread(str(shot))[..., :3]
    assert img.shape[:2] == (800, 1200)
    assert float(img.var()) > 1e-3  # not blank
    assert np.mean(img.sum(axis=-1) < 2.9) > 0.02  # a few per cent of the page is drawn
    red = (img[..., 0] > 0.75) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)
    green = (img[..., 1] > 0.4) & (img[..., 0] < 0.3) & (img[..., 2] < 0.3)
    assert red.sum() > 20  # the threat track
    assert green.sum() > 20  # hovering UAVs on their slots
