"""Image-based visual servoing: -lambda L^+ (m - m*), the interaction matrix at the
current points and the desired depths, on the consistent points; it needs no pose, and
holds only without a fresh frame or with fewer than MIN_IMAGE_POINTS consistent points."""

import numpy as np

from drake_vs.core.camera import normalize_visible
from drake_vs.core.law import Law, View
from drake_vs.core.laws.pbvs import without_points
from drake_vs.core.switching import S1, Mode, ibvs_twist

_HOLD = int(Mode.HOLD)
MIN_IMAGE_POINTS = 4  # 8 image coordinates for the twist's 6


def step(spec, _params, view: View, memory: np.ndarray):
    if without_points(view, MIN_IMAGE_POINTS):
        return _HOLD, np.zeros(6), memory
    c = view.consistent
    m = normalize_visible(view.pixels, c, spec.K_hat_inv)
    return S1, ibvs_twist(m, spec.m_desired[c], spec.depths_desired[c], spec.gains.image), memory


LAW = Law("ibvs", step)
