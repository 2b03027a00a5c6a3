"""The target's points found in a rendered colour image.

Each target point carries a small sphere, a marker, of its own fully saturated hue
(`marker_colours`): the detector tells the points apart by colour, so that a point that
is hidden or leaves the image cannot be confused with another (tracking from the last
frame, as ViSP's dot trackers do, would lose its identity at a hidden point's return).
Anything less saturated (the background, a robot painted in the usual greys, whites and
muted colours) is not a marker.

A marker is seen when at least MIN_PIXELS pixels of its hue show and none of them lies on
the image border: one cut by the border has a biased centre and is leaving the image.
Its pixel is the centroid of those pixels, pixel centres at half-integers, so that the
image spans [0, width] x [0, height] as in camera.project.
"""

import colorsys

import numpy as np

SATURATION_MIN = 0.75  # a marker pixel's least saturation (HSV, 0..1); markers are 1
VALUE_MIN = 0.2  # its least value (brightness, 0..1): the markers' shaded side is still seen
HUE_TOLERANCE = 0.35  # the largest hue offset from a marker's, as a fraction of the hues' spacing
MIN_PIXELS = 3
# The detector's error against the exact projection, in each of u and v [px]: the
# standard deviation measured on Example 2 (python -m drake_vs.bench; tests/test_rendered.py checks it),
# which the estimator assumes for a rendered camera unless told otherwise.
DETECTOR_PIXEL_NOISE = 0.15


def marker_colours(n: int) -> np.ndarray:
    """The RGB colours (n, 3) in [0, 1] of n markers: hues evenly spaced, saturation and
    value 1 (point 0 red, then toward yellow, green, blue and magenta)."""
    return np.array([colorsys.hsv_to_rgb(i / n, 1.0, 1.0) for i in range(n)]).reshape(n, 3)


def detect_markers(rgba: np.ndarray, n: int) -> np.ndarray:
    """The measurement (3n) of n markers in a colour image rgba (H, W, 4) uint8 (as Drake's
    ImageRgba8U holds it): the pixel (u, v) [px] of each marker, NaN where it is not seen,
    then 1 for each seen, else 0 (camera.split_measurement)."""
    import cv2  # the vision extra

    hsv = cv2.cvtColor(cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), cv2.COLOR_RGB2HSV_FULL)  # each 0..255
    hue, saturation, value = (hsv[..., k] for k in range(3))
    candidate = (saturation >= 255 * SATURATION_MIN) & (value >= 255 * VALUE_MIN)
    rows, columns = np.nonzero(candidate)
    position = hue[rows, columns] * (n / 256.0)  # in units of the hues' spacing
    label = np.rint(position).astype(int) % n
    keep = np.abs(position - np.rint(position)) <= HUE_TOLERANCE
    rows, columns, label = rows[keep], columns[keep], label[keep]
    count = np.bincount(label, minlength=n)
    height, width = hue.shape
    on_border = (rows == 0) | (rows == height - 1) | (columns == 0) | (columns == width - 1)
    seen = (count >= MIN_PIXELS) & (np.bincount(label[on_border], minlength=n) == 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.bincount(label, weights=columns, minlength=n) / count + 0.5
        v = np.bincount(label, weights=rows, minlength=n) / count + 0.5
    pixels = np.where(seen[:, None], np.column_stack((u, v)), np.nan)
    return np.concatenate((pixels.ravel(), seen.astype(float)))
