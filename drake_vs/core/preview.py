"""The camera's path under the servo with an ideal camera and carrier: a preview."""

import numpy as np

from drake_vs.core.camera import measure
from drake_vs.core.motion import moved_matrix34
from drake_vs.core.servo import ServoCore, ServoSpec
from drake_vs.core.switching import Mode


def servo_path(spec: ServoSpec, p_WP: np.ndarray, K: np.ndarray, size: tuple, X_WC: np.ndarray, ticks: int):
    """The camera poses [R_WC | p_WC] (k, 3, 4), one a tick from X_WC (3, 4) on, that the
    servo core's ticks give on the exact projection of the points p_WP (n, 3) [m]
    (intrinsics K, image size (width, height) [px]) with the camera moved exactly by the
    twists: at most `ticks` ticks, until the servo has converged or holds."""
    core = ServoCore(spec)
    n = len(p_WP)
    poses = [np.asarray(X_WC, dtype=float)]
    for _ in range(ticks - 1):
        x = measure(p_WP, poses[-1], K, *size)
        core.advance(x[: 2 * n].reshape(n, 2), x[2 * n :])
        mode, twist = core.command[6], core.command[:6]
        if mode in (Mode.CONVERGED, Mode.HOLD):
            break
        poses.append(moved_matrix34(poses[-1], np.ascontiguousarray(twist), spec.period))
    return np.array(poses)
