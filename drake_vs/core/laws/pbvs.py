"""Position-based visual servoing: law (1) of Chesi et al., on the estimated pose alone,
blind to the image border."""

import numpy as np

from drake_vs.core.estimation import EstimateStatus
from drake_vs.core.law import Law, View
from drake_vs.core.switching import S1, Mode, pose_twist

_HOLD = int(Mode.HOLD)
NO_POSE = (int(EstimateStatus.TOO_FEW_POINTS), int(EstimateStatus.DEGENERATE))


def held(view: View) -> bool:
    """Whether a law on the pose holds at this tick: no fresh frame, or too few consistent
    points (or a degenerate view) for a pose estimate."""
    return not view.fresh or view.status in NO_POSE


def without_points(view: View, least: int) -> bool:
    """Whether a law on the image alone holds at this tick: no fresh frame, or fewer than
    `least` consistent points (whatever became of the pose estimate)."""
    return not view.fresh or int(view.consistent.sum()) < least


def step(spec, _params, view: View, memory: np.ndarray):
    if held(view):
        return _HOLD, np.zeros(6), memory
    return S1, pose_twist(S1, view.r, view.t_dir, view.parallax, view.error, spec.gains), memory


LAW = Law("pbvs", step)
