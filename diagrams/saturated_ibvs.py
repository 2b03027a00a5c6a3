"""A law of one's own: IBVS whose twist is saturated, so that no point moves faster than
the servo can follow. Run it with example2_own_law.yaml, which names this file.

IBVS commands [omega; v] = -lambda L^+ (m - m*) (frame C) [rad/s; m/s], which is
largest far from the goal, where a real camera's points blur and the image bands are
crossed in one tick. Here each part is scaled down, keeping its direction, to at most
max_rotation [rad/s] and max_translation [m/s].
"""

from dataclasses import dataclass

import numpy as np

from drake_vs.core.camera import normalize_visible
from drake_vs.core.laws import Law, View
from drake_vs.core.switching import S1, Mode, ibvs_twist


@dataclass
class SaturatedIbvsConfig:
    """controller.law_parameters of the scenario."""

    max_rotation: float = 0.1  # |omega| at most [rad/s]
    max_translation: float = 0.05  # |v| at most [m/s]


def check(config: SaturatedIbvsConfig, scenario) -> str | None:
    """A problem with the parameters in one line, or None."""
    if not (config.max_rotation > 0 and config.max_translation > 0):
        return "max_rotation and max_translation must be positive"
    return None


def saturated(twist: np.ndarray, max_rotation: float, max_translation: float) -> np.ndarray:
    """The twist with omega and v each scaled down to their bound, directions kept."""
    out = twist.copy()
    for part, bound in ((slice(0, 3), max_rotation), (slice(3, 6), max_translation)):
        size = np.linalg.norm(out[part])
        if size > bound:
            out[part] *= bound / size
    return out


def step(spec, config: SaturatedIbvsConfig, view: View, memory: np.ndarray):
    """(mode, twist, memory): HOLD without a fresh frame or with too few points seen
    where they were predicted; else S1 and the saturated IBVS twist."""
    seen = view.consistent
    if not view.fresh or seen.sum() < 4:
        return int(Mode.HOLD), np.zeros(6), memory
    m = normalize_visible(view.pixels, seen, spec.K_hat_inv)
    twist = ibvs_twist(m, spec.m_desired[seen], spec.depths_desired[seen], spec.gains.image)
    return S1, saturated(twist, config.max_rotation, config.max_translation), memory


LAW = Law("saturated_ibvs", step, config=SaturatedIbvsConfig, check=check)
