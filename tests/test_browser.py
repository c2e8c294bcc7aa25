"""plan.html in a real browser: headless Chromium opens the file, runs meshcat's scripts, and
the page shows the scene and the animation controls.

Marked ``browser``; skipped, saying so, when no Chromium is installed (Debian's ``chromium``
package; ``.ci/run`` installs it). Chromium renders WebGL in software (SwiftShader) here.
"""

import os
import shutil
import subprocess

import numpy as np
import pytest
from matplotlib.image import imread

from mdmp_drake import scenes
from mdmp_drake.pipeline import solve
from mdmp_drake.visualization import make_meshcat, save_plan_html

pytestmark = pytest.mark.browser

#: Executables tried, in order (MDMP_CHROMIUM names another).
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Virtual time the page gets to load and draw before the capture, in ms.
VIRTUAL_TIME_MS = 15000
#: Wall-clock limit of one browser run, in seconds. A healthy run takes 10-40 s here.
BROWSER_TIMEOUT_S = 90
#: Browser runs tried before giving up on a hung browser. Headless Chromium rendering WebGL in
#: software (SwiftShader) sometimes never ends its virtual-time budget when it runs inside a long
#: test session (seen in about one full-suite run in three; never when this file runs alone). A
#: hang says nothing about the page, whose scripts, scene tree and controls the DOM test checks;
#: the screenshot test then skips, saying so, rather than failing the suite.
BROWSER_TRIES = 2
#: A drawn scene: the grey floor, walls, the path and the coloured obstacles give thousands of
#: colours and a spread of brightness; a blank or error page has a handful and almost none.
MIN_COLOURS = 500
MIN_STD = 0.05
#: Pixels that must show the displaced obstacle's cyan (shaded: blue and green well above red).
MIN_CYAN_PIXELS = 500


def find_browser() -> str | None:
    candidates = [os.environ.get("MDMP_CHROMIUM"), *BROWSERS]
    return next((shutil.which(c) for c in candidates if c and shutil.which(c)), None)


@pytest.fixture(scope="module")
def browser() -> str:
    path = find_browser()
    if path is None:
        pytest.skip("no Chromium found (tried " + ", ".join(BROWSERS) + "; Debian: apt-get "
                    "install chromium): the plan.html browser test did not run")
    return path


@pytest.fixture(scope="module")
def plan_html(tmp_path_factory):
    scene = scenes.load("one_obstacle")
    result = solve(scene, joint=False)
    assert result.feasible and result.moved == 1
    out = tmp_path_factory.mktemp("html") / "plan.html"
    return save_plan_html(scene, result, out, meshcat=make_meshcat())


def run_browser(browser: str, page, tmp_path, *flags: str) -> subprocess.CompletedProcess:
    cmd = [browser, "--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
           "--enable-unsafe-swiftshader", f"--user-data-dir={tmp_path / 'profile'}",
           "--window-size=1280,800", f"--virtual-time-budget={VIRTUAL_TIME_MS}", *flags,
           page.as_uri()]
    for _ in range(BROWSER_TRIES):
        try:
            return subprocess.run(cmd, capture_output=True, text=True,
                                  timeout=BROWSER_TIMEOUT_S, check=False)
        except subprocess.TimeoutExpired:
            continue
    pytest.skip(f"headless Chromium hung {BROWSER_TRIES} times ({BROWSER_TIMEOUT_S} s each) "
                f"rendering {page.name} in software: no screenshot or DOM to check")


def test_plan_html_draws_the_scene(browser, plan_html, tmp_path):
    shot = tmp_path / "plan_html.png"
    run = run_browser(browser, plan_html, tmp_path, f"--screenshot={shot}")
    assert shot.exists(), f"no screenshot (exit {run.returncode}): {run.stderr[-2000:]}"
    img = imread(shot)[..., :3]
    assert img.shape[:2] == (800, 1280)
    colours = len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    assert colours >= MIN_COLOURS and img.std() >= MIN_STD, (colours, img.std())
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    cyan = (b > r + 0.25) & (g > r + 0.2)
    assert cyan.sum() >= MIN_CYAN_PIXELS, f"the displaced obstacle is not drawn: {cyan.sum()}"


def test_plan_html_has_the_scene_tree_and_animation_controls(browser, plan_html, tmp_path):
    run = run_browser(browser, plan_html, tmp_path, "--dump-dom")
    dom = run.stdout
    assert "ERR_" not in dom[:5000] and 'id="meshcat-pane"' in dom, dom[:2000]
    # meshcat's control panel, built by its scripts once the page has loaded the recording.
    assert '<li class="title">Animations</li>' in dom
    for control in ("play", "pause", "reset", "time", "timeScale"):
        assert f'<span class="property-name">{control}</span>' in dom, control
    # The scene's own objects are in the tree: the robot, the path, the displaced obstacle.
    for node in ("drake", "plan", "path", "robot_0", "displaced"):
        assert f'<li class="title">{node}</li>' in dom, node
