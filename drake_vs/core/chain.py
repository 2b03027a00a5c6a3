"""What a camera's chain does to its detections on the way to the controller: frames lost,
and wrong matches.

A detector that matches features to the desired view now and then reports a wrong
match: here, with probability `outliers` per point and frame, a pixel drawn uniformly in
the image, the point counted as seen (whether or not it was). A frame is lost, with
probability `drop`, as a whole: it never arrives, and the controller is told so (the
measurement's `arrived` flag, camera.STAMP), never handed the last frame again as new.
"""

import numpy as np

from drake_vs.core.camera import stamped

CHAIN_STREAM = 1  # the chain's random stream beside the pixel noise's, for the same seed and time


def corrupt(detections: np.ndarray, exposure: float, rng, width: float, height: float, outliers: float, drop: float):
    """The frame of detections (3n) exposed at `exposure` [s] as it will arrive
    (3n + STAMP), and what happened to it: (frame, dropped, wrong (n,) bool). rng draws,
    in a fixed order whatever the outcome, the drop, then a draw per point for a wrong
    match and its pixel."""
    n = detections.shape[0] // 3
    dropped = rng.uniform() < drop
    wrong = rng.uniform(size=n) < outliers
    pixels = rng.uniform(size=(n, 2)) * (width, height)
    if dropped:
        return stamped(np.zeros(3 * n), exposure, arrived=False), True, np.zeros(n, bool)
    frame = detections.copy()
    frame[: 2 * n].reshape(n, 2)[wrong] = pixels[wrong]
    frame[2 * n : 3 * n][wrong] = 1.0
    return stamped(frame, exposure), False, wrong
