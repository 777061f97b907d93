"""The live view in a real browser: Debian's chromium driven by playwright (``executable_path``; no browser
is downloaded). A real ``controller run --view`` of paper-fig5: the page draws the robots where the world
has them, they move, and a second browser that connects mid-run sees the same world (the same frames, the
trails so far, the scene)."""

from __future__ import annotations

import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
VIEW = re.compile(r"^view on (http://127\.0\.0\.1:\d+/)$")
COLOURS = ["#1f77b4", "#ff7f0e"]

pytestmark = pytest.mark.timeout(90)

# Each robot's pose in the frame on the canvas, and the canvas's colour half a radius behind its centre
# (behind: the heading line runs from the centre forwards).
PROBE = """() => {
  const s = window.dcf2, f = s.drawn, dpr = window.devicePixelRatio || 1;
  const ctx = document.getElementById("world").getContext("2d");
  return s.scene.robots.map((r, i) => {
    const [x, y, th] = f.robots[i];
    const bx = x - 0.5 * r.radius * Math.cos(th), by = y - 0.5 * r.radius * Math.sin(th);
    const [px, py] = s.toCanvas(bx, by);
    const d = ctx.getImageData(Math.round(px * dpr), Math.round(py * dpr), 1, 1).data;
    return { t: f.t, x, y, rgb: [d[0], d[1], d[2]] };
  });
}"""


def _chromium() -> str:
    path = os.environ.get("CHROMIUM") or shutil.which("chromium")
    if path is None:
        pytest.fail("no chromium browser: install Debian's package (apt-get install chromium; make test does) "
                    "or set CHROMIUM to its binary")
    return path


def _rgb(hexcol: str) -> tuple[int, int, int]:
    return (int(hexcol[1:3], 16), int(hexcol[3:5], 16), int(hexcol[5:7], 16))


@pytest.fixture
def live_run(tmp_path: Path) -> Iterator[str]:
    """``controller run paper-fig5 --speed 2 --view 0``; yields the page's URL, then stops the run (SIGINT)."""
    cmd = [sys.executable, "-m", "controller", "run", str(ROOT / "scenarios" / "paper-fig5.toml"), "--speed", "2",
           "--view", "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()
        m = VIEW.match(line)
        assert m, f"expected 'view on http://127.0.0.1:<port>/', got {line!r}"
        yield m[1]
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()


def _probe(page: Any) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = page.evaluate(PROBE)
    return out


def _assert_drawn(robots: list[dict[str, Any]]) -> None:
    for i, r in enumerate(robots):
        want = _rgb(COLOURS[i])
        assert all(abs(a - b) <= 12 for a, b in zip(r["rgb"], want, strict=True)), \
            f"robot {i} at ({r['x']:.2f}, {r['y']:.2f}): canvas colour {r['rgb']}, expected its colour {want}"


def test_live_view_draws_moving_robots_and_a_late_viewer_sees_the_same_world(live_run: str) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=_chromium(), args=["--no-sandbox"])
        try:
            first = browser.new_page(viewport={"width": 1000, "height": 700})
            first.goto(live_run)
            first.wait_for_function("window.dcf2 && window.dcf2.drawn && window.dcf2.drawn.t > 2", timeout=30_000)
            before = _probe(first)
            _assert_drawn(before)
            first.wait_for_function(f"window.dcf2.drawn.t > {before[0]['t'] + 2.0}", timeout=20_000)
            after = _probe(first)
            _assert_drawn(after)
            moved = [((a["x"] - b["x"]) ** 2 + (a["y"] - b["y"]) ** 2) ** 0.5 for a, b in zip(after, before,
                                                                                              strict=True)]
            # at least one robot drives on (the other may be waiting for the shuttle in these 2 s)
            assert max(moved) > 0.1, f"robots moved {moved} m in 2 simulated s"
            assert re.search(r"field|evasion|capped|recovery", first.inner_text("#robots")), "no planner stage shown"

            second = browser.new_page(viewport={"width": 800, "height": 600})
            second.goto(live_run)
            second.wait_for_function("window.dcf2 && window.dcf2.drawn", timeout=20_000)
            _assert_drawn(_probe(second))
            time.sleep(0.5)
            late = second.evaluate("[window.dcf2.frame.t, window.dcf2.frame.robots, window.dcf2.scene.name, "
                                   "window.dcf2.trails[0].length]")
            seen = first.evaluate(f"[window.dcf2.recent.get({late[0]}) || null, window.dcf2.scene.name]")
            assert seen[0] is not None, f"the first viewer never got the frame at t = {late[0]}"
            assert seen[0] == late[1] and seen[1] == late[2] == "paper-fig5"
            assert late[3] > 10, "the late viewer was not sent the trails so far"
        finally:
            browser.close()


SHORT = """
name = "short-replay"
time_limit_s = 30
[[robots]]
name = "r1"
start = [0.0, 0.0, 0.0]
goal = [1.2, 0.5]
"""


def test_replay_page_scrubs_a_recorded_run(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    (tmp_path / "short.toml").write_text(SHORT)
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "controller", "run", str(tmp_path / "short.toml"), "--virtual-time",
                          "--record", "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr[-400:]
    proc = subprocess.Popen([sys.executable, "-m", "controller", "view", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout is not None
        m = VIEW.match(proc.stdout.readline().strip())
        assert m
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=_chromium(), args=["--no-sandbox"])
            try:
                page = browser.new_page(viewport={"width": 900, "height": 600})
                page.goto(m[1])
                page.wait_for_function("window.dcf2 && window.dcf2.replay.length > 10 && window.dcf2.drawn")
                page.click("#play")  # pause
                n = page.evaluate("window.dcf2.replay.length")
                page.eval_on_selector("#slider", "(s, n) => { s.value = n - 1; s.dispatchEvent(new Event('input')); }",
                                      n)
                page.wait_for_function("window.dcf2.drawn === window.dcf2.replay[window.dcf2.replay.length - 1]")
                end = _probe(page)[0]
                _assert_drawn([end])
                assert math.hypot(end["x"] - 1.2, end["y"] - 0.5) < 0.15
                page.eval_on_selector("#slider", "s => { s.value = 0; s.dispatchEvent(new Event('input')); }")
                page.wait_for_function("window.dcf2.drawn === window.dcf2.replay[0]")
                start = _probe(page)[0]
                _assert_drawn([start])
                assert abs(start["x"]) < 1e-6 and abs(start["y"]) < 1e-6 and start["t"] == 0.0
            finally:
                browser.close()
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
        if proc.stdout is not None:
            proc.stdout.close()
