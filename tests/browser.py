"""Real-browser screenshots of web pages (Meshcat) with headless Chromium.

``screenshot`` loads a page in a fresh headless Chromium, lets it run for a fixed
amount of *virtual* time and returns the rendered viewport as an image array.
WebGL works headless through SwiftShader (Chromium's CPU rasteriser), so Meshcat's
three.js scene is really drawn; ``webgl=False`` switches WebGL off and is the
negative control: Meshcat then draws nothing and the page is one flat colour.

``rendered_colours`` turns "the page shows a scene, not a blank page" into a number,
and ``SCENE_MIN_COLOURS`` is the threshold the tests use (see its comment for the
measurements behind it).

Tests request the ``chromium`` fixture (import ``chromium_fixture`` into the test
module to make it visible): without a chromium binary they are skipped, except under
CI (environment variable ``CI`` set and non-empty), where a missing browser is a
failure because CI installs it.
"""

import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

CHROMIUM = shutil.which("chromium")

# Flags for a quiet, reproducible headless run. WebGL needs --enable-unsafe-swiftshader:
# without it the software fallback still works today but Chromium logs that it is
# deprecated. The network flags stop Chromium's own background traffic (updates,
# sync, QUIC probes), so a run only fetches the page under test. Without
# --run-all-compositor-stages-before-draw, on a loaded machine (a sweep running beside
# it) the virtual time of the replay page never ran out in 3 of 14 tries, and Chromium
# hung; with it, 20 of 20 finished.
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--run-all-compositor-stages-before-draw",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
)

# Wall-clock seconds allowed on top of the virtual-time budget (start-up, shut-down).
STARTUP_TIMEOUT_S = 60

# Quantisation for rendered_colours: 16 levels per RGB channel.
COLOUR_LEVELS = 16

# A page counts as "a scene" with at least this many distinct quantised colours.
# Measured on an 800x600 Meshcat page with one red box (Chromium 156, SwiftShader):
#   live page (server)              72
#   StaticHtml replay (file://)     57
#   either page with --disable-webgl 1   (uniformly white)
# 20 sits well between the two, and above 16, the most any grey-only page (e.g. black
# error text anti-aliased on white, measured 16) can reach at 16 levels per channel.
# It tells a drawn page from a blank one, not a 3-D scene from coloured text (a red
# heading on white measured 31), so tests also check what is drawn (e.g. a red box).
SCENE_MIN_COLOURS = 20


class ChromiumError(RuntimeError):
    """Chromium failed, timed out, or wrote no screenshot."""


def screenshot(
    url: str,
    out_png: Path,
    webgl: bool = True,
    budget_ms: int = 3000,
    size: tuple[int, int] = (800, 600),
    binary: str | None = None,
) -> np.ndarray:
    """Load ``url`` in headless Chromium and return its viewport as an image.

    Chromium runs with a fresh, temporary profile (``--user-data-dir``) every time and
    stops after ``budget_ms`` of virtual time (``--virtual-time-budget``), which lets
    the page's scripts and animation frames run without real waiting. ``size`` is the
    window's (width, height) in pixels. With ``webgl=False`` WebGL is disabled.

    The PNG is written to ``out_png`` and returned as read by ``matplotlib.image.imread``:
    a float array in [0, 1] of shape (height, width, 3) or (height, width, 4).
    ``binary`` defaults to ``CHROMIUM``. Raises ``ChromiumError`` when Chromium is
    missing, exits non-zero, runs out of time, or writes no file.
    """
    binary = binary or CHROMIUM
    if binary is None:
        raise ChromiumError("chromium is not installed (not found on PATH)")
    out_png = Path(out_png).resolve()
    out_png.unlink(missing_ok=True)  # never mistake an old file for this run's output
    width, height = size
    timeout_s = budget_ms / 1000 + STARTUP_TIMEOUT_S
    # A headless Chromium now and then never finishes its virtual time (seen once in
    # dozens of runs, on an idle machine): such a hang gets one more try, with a new profile.
    for attempt in range(2):
        with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
            cmd = [
                binary,
                *FLAGS,
                *([] if webgl else ["--disable-webgl"]),
                f"--user-data-dir={profile}",
                f"--virtual-time-budget={budget_ms}",
                f"--window-size={width},{height}",
                f"--screenshot={out_png}",
                url,
            ]
            # Own process group, so a timeout also ends the renderer and GPU processes.
            proc = subprocess.Popen(
                cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
            )
            try:
                stdout, stderr = proc.communicate(timeout=timeout_s)
                break
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()
                if attempt == 1:
                    raise ChromiumError(f"chromium took longer than {timeout_s:.0f} s on {url}, twice") from None
    # The last lines of output, without the noise of a machine with no D-Bus session.
    log = "\n".join([line for line in (stdout + stderr).splitlines() if "dbus/" not in line][-20:])
    if proc.returncode != 0:
        raise ChromiumError(f"chromium exited with {proc.returncode} on {url}; last output:\n{log}")
    if not out_png.is_file() or out_png.stat().st_size == 0:
        raise ChromiumError(f"chromium wrote no screenshot for {url}; last output:\n{log}")
    return matplotlib.image.imread(out_png)


def rendered_colours(image: np.ndarray, levels: int = COLOUR_LEVELS) -> int:
    """Number of distinct colours in ``image`` after quantising each RGB channel to ``levels`` levels.

    Alpha is ignored. A blank page is 1; a rendered 3-D scene (shading, grid, sky
    gradient) has dozens. Quantising keeps the count from depending on single-bit
    differences from rasterisation or PNG encoding. Compare with ``SCENE_MIN_COLOURS``.
    """
    rgb = np.asarray(image, dtype=float)[..., :3]
    quantised = np.clip((rgb * levels).astype(int), 0, levels - 1)
    return len(np.unique(quantised.reshape(-1, 3), axis=0))


@pytest.fixture(name="chromium")
def chromium_fixture() -> str:
    """Path of the chromium binary; skips the test without one, or fails it under CI."""
    if CHROMIUM is None:
        reason = "chromium is not installed (not found on PATH); browser tests need it"
        if os.environ.get("CI"):
            pytest.fail(f"{reason}, and CI is set: CI must install chromium", pytrace=False)
        pytest.skip(reason)
    return CHROMIUM
