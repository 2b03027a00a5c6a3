"""A run's record: one row per control tick, and the arrays of trajectory.npz.

No simulator is needed to read or use one: figures, summaries and reports start here.
"""

import enum
from dataclasses import dataclass, field, fields

import numpy as np


class CarrierStatus(enum.IntEnum):
    """Whether the carrier (the free-flying camera, an arm) follows the commanded twist."""

    OK = 0
    STUCK = 1  # differential IK could only follow a negligible fraction of the twist (a joint limit)
    NO_SOLUTION = 2  # differential IK found no feasible joint velocity
    DEPARTED = 3  # the camera's achieved motion over a tick departed from the one planned (lag, a limit)
    SINGULAR = 4  # the arm came so near a singularity that it slowed to a stop


# Why a run that the carrier ended stopped, for the summary and the sweep tables.
STOP_REASONS = {
    CarrierStatus.STUCK: "a joint limit: differential IK could follow almost none of the twist",
    CarrierStatus.NO_SOLUTION: "differential IK found no feasible joint velocity",
    CarrierStatus.DEPARTED: "the camera's achieved motion departed from the one planned",
    CarrierStatus.SINGULAR: "the arm slowed to a stop near a singularity",
}


@dataclass
class ArmRecord:
    """What an arm run adds: one row per control tick, and the arm's setting."""

    q: np.ndarray  # (N, nq) joint positions [rad]
    # The twist that moved the camera over the tick before each row, from the joint
    # positions through the robot's model (what the servo predicts with)
    omega_achieved: np.ndarray  # (N, 3) angular velocity of frame C, in C [rad/s]
    v_achieved: np.ndarray  # (N, 3) linear velocity of frame C, in C [m/s]
    manipulability: np.ndarray  # (N,) Yoshikawa's, of the camera's Jacobian (arm_systems.manipulability)
    limit_distance: np.ndarray  # (N,) the smallest distance of a joint to its limit [rad]
    # The arm's least room along the servo's previewed way from its start (carriers.arm.
    # path_room, a fraction of the start's floors); 0: it cannot follow that way (out of
    # its reach or its joint limits, or through a singularity), and will stop on it.
    path_room: float
    robot_status: int  # CarrierStatus at the end of the run
    joint_names: np.ndarray  # (nq,) str, the joints of q in order
    base_position: np.ndarray  # (3,) p_WB [m], B the robot model's body welded to the world
    base_rotation: np.ndarray  # (3, 3) R_WB
    # (2, nb, 3) p_WL [m]: the origin of each body L of the robot's model (index order) at
    # the first row and at the last, for drawing the arm
    link_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))


@dataclass
class Trajectory:
    """One row per control tick; docs/simulating.md gives the units and frames."""

    time: np.ndarray  # (N,) [s]
    camera_position: np.ndarray  # (N, 3) p_WC [m]
    camera_rotation: np.ndarray  # (N, 3, 3) R_WC
    image_points: np.ndarray  # (N, n, 2) true projections [px]
    depth: np.ndarray  # (N, n) [m]
    state: np.ndarray  # (N,) Mode
    omega: np.ndarray  # (N, 3) commanded [rad/s], frame C
    v: np.ndarray  # (N, 3) commanded [m/s], frame C
    # The factor the core scaled the law's twist by, and what set it (core.speed.LIMITS:
    # 0 the law's own, 1 the guard of assumption 1, 2 the budget, 3 speed fastest's step)
    speed_factor: np.ndarray  # (N,)
    speed_limit: np.ndarray  # (N,) int
    image_error: np.ndarray  # (N,) measured, eq. (2) [normalised units]
    estimate_status: np.ndarray  # (N,) EstimateStatus
    estimate_residual: np.ndarray  # (N,) RMS residual of the chosen model [px]
    r_estimate: np.ndarray  # (N, 3) estimated axis-angle of R_CW [rad]
    t_dir_estimate: np.ndarray  # (N, 3) estimated direction of p_CW, frame C (zero without translation)
    parallax: np.ndarray  # (N,) estimated mean parallax [rad]
    # The frame the controller's estimate came from, and the chain's faults
    frame_exposure: np.ndarray  # (N,) exposure time of the frame of the tick's estimate [s] (-inf: none yet)
    frame_fresh: np.ndarray  # (N,) bool: that frame arrived at this tick (else the last estimate was carried)
    point_status: np.ndarray  # (N, n) int: 0 not seen, 1 consistent, 2 inconsistent (not where predicted)
    frame_dropped: np.ndarray  # (N,) bool: the frame exposed at this tick was lost
    wrong_matches: np.ndarray  # (N, n) bool: the points of the frame exposed at this tick that were wrong matches
    carrier_status: np.ndarray  # (N,) CarrierStatus: whether the carrier followed over the tick before
    wall_time: float  # [s] spent simulating
    arm: ArmRecord | None = None  # arm runs only
    # A rendered camera's images at a few ticks: (time [s], RGB (H, W, 3) uint8); not in trajectory.npz
    camera_frames: list = field(default_factory=list)

    def arrays(self) -> dict:
        """The arrays of trajectory.npz: every per-tick field, and the arm's when there is one."""
        skipped = ("wall_time", "arm", "camera_frames")
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skipped}
        if self.arm is not None:
            arrays.update({f.name: getattr(self.arm, f.name) for f in fields(self.arm)})
        return arrays
