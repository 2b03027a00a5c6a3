"""Drake's Meshcat pages really render in a browser: headless Chromium screenshots.

Each test draws a red box in Meshcat and checks the screenshot shows a scene (by
``rendered_colours``) with the box in it (clearly red pixels near the middle, where
Meshcat's default camera looks at the origin). Controls: with WebGL disabled the same
page is blank, and once the box is deleted the scene has no red pixels.
"""

import gc
import socket

import numpy as np
from browser import SCENE_MIN_COLOURS, rendered_colours, screenshot
from pydrake.geometry import Box, Meshcat, MeshcatParams, Rgba

BOX_PATH = "/test/box"

# The 0.3 m box covers 1701 clearly red pixels of the 800x600 screenshot (about 40x46 px),
# centred on the image, both live and in the replay; 500 leaves room for changes in
# Meshcat's camera or lighting while no other part of the scene is red (0 pixels without the box).
BOX_MIN_RED_PIXELS = 500


def red_mask(image: np.ndarray) -> np.ndarray:
    """Pixels that are clearly red: the box's faces are about (0.88, 0, 0.04) and (1, 0.22, 0.12)."""
    r, g, b = (image[..., i] for i in range(3))
    return (r > 0.7) & (g < 0.3) & (b < 0.3)


def assert_shows_red_box(image: np.ndarray):
    assert rendered_colours(image) >= SCENE_MIN_COLOURS, "the page shows no scene"
    red = red_mask(image)
    assert red.sum() >= BOX_MIN_RED_PIXELS, f"only {red.sum()} red pixels: the box is not drawn"
    height, width = red.shape
    row, col = np.argwhere(red).mean(axis=0)
    assert height / 3 < row < 2 * height / 3 and width / 3 < col < 2 * width / 3, (
        f"the box is not in the middle of the view (centroid at row {row:.0f}, column {col:.0f})"
    )


def meshcat_with_red_box() -> Meshcat:
    meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    meshcat.SetObject(BOX_PATH, Box(0.3, 0.3, 0.3), Rgba(1, 0, 0, 1))
    return meshcat


def test_live_meshcat_page_renders_the_box(chromium, tmp_path):
    meshcat = meshcat_with_red_box()
    url = meshcat.web_url()

    scene = screenshot(url, tmp_path / "scene.png", binary=chromium)
    assert scene.shape[:2] == (600, 800)
    assert_shows_red_box(scene)

    # Negative control: without WebGL, the same page draws nothing.
    blank = screenshot(url, tmp_path / "no_webgl.png", webgl=False, binary=chromium)
    assert rendered_colours(blank) < SCENE_MIN_COLOURS
    assert not red_mask(blank).any()

    # The red pixels are the box: without it the scene is still drawn, with no red.
    meshcat.Delete(BOX_PATH)
    empty = screenshot(url, tmp_path / "no_box.png", binary=chromium)
    assert rendered_colours(empty) >= SCENE_MIN_COLOURS
    assert not red_mask(empty).any()


def test_static_html_replays_the_box_without_a_server(chromium, tmp_path):
    meshcat = meshcat_with_red_box()
    port = meshcat.port()
    page = tmp_path / "meshcat.html"
    page.write_text(meshcat.StaticHtml(), encoding="utf-8")

    # Shut the server down, and check nothing answers on its port any more.
    del meshcat
    gc.collect()
    with socket.socket() as probe:
        assert probe.connect_ex(("localhost", port)) != 0, "the Meshcat server is still running"

    assert_shows_red_box(screenshot(page.as_uri(), tmp_path / "replay.png", binary=chromium))
