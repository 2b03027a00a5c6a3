"""LeafSystems that put the servo's camera on the arm's flange.

In the arm diagram the plant's world frame W is the desired camera frame (the servo's
world frame), so the camera pose read from the plant is directly the servo's X_WC.
"""

import numba
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_vs.carriers.robot import base_body
from drake_vs.core import CACHE_KERNELS
from drake_vs.core.motion import body_twist
from drake_vs.results.trajectory import CarrierStatus

_STATUS = {
    DifferentialInverseKinematicsStatus.kSolutionFound: CarrierStatus.OK,
    DifferentialInverseKinematicsStatus.kStuck: CarrierStatus.STUCK,
    DifferentialInverseKinematicsStatus.kNoSolutionFound: CarrierStatus.NO_SOLUTION,
}


def declare_cache(system: LeafSystem, description: str, calc, prerequisites) -> object:
    """A cache entry holding the Python object calc(context) returns."""

    def update(context, value):
        value.set_value(calc(context))

    return system.DeclareCacheEntry(
        description, ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=update), prerequisites
    )


class ArmCamera(LeafSystem):
    """The camera frame C on the arm, measured from the plant's state.

    Input ``body_poses`` (the plant's output). Outputs ``X_WC`` (RigidTransform) and
    ``pose`` (12), the same pose as the rows of [R_WC | p_WC].
    """

    def __init__(self, plant, camera_frame):
        super().__init__()
        self._body_index = int(camera_frame.body().index())
        self._X_BC = camera_frame.GetFixedPoseInBodyFrame()
        self._poses = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareAbstractOutputPort("X_WC", lambda: AbstractValue.Make(RigidTransform()), self._calc_X_WC)
        self.DeclareVectorOutputPort("pose", 12, self._calc_pose)

    def _X_WC(self, context) -> RigidTransform:
        return self._poses.Eval(context)[self._body_index] @ self._X_BC

    def _calc_X_WC(self, context, output):
        output.set_value(self._X_WC(context))

    def _calc_pose(self, context, output):
        output.SetFromVector(self._X_WC(context).GetAsMatrix34().ravel())


def manipulabilities(plant, camera_frame, q: np.ndarray) -> np.ndarray:
    """The manipulability at each of the joint configurations q (N, nq) [rad] (N,)."""
    context = plant.CreateDefaultContext()
    scale = reach(plant, camera_frame)
    values = np.empty(len(q))
    for k, q_k in enumerate(q):
        plant.SetPositions(context, q_k)
        values[k] = manipulability(camera_jacobian(plant, context, camera_frame), scale)
    return values


def body_origins(plant, model, q: np.ndarray) -> np.ndarray:
    """p_WB (N, nb, 3) [m]: the origin of each body of the model instance (in index
    order) at each configuration q (N, nq) [rad] of the plant."""
    context = plant.CreateDefaultContext()
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(model)]
    origins = np.empty((len(q), len(bodies), 3))
    for k, q_k in enumerate(q):
        plant.SetPositions(context, q_k)
        origins[k] = [body.EvalPoseInWorld(context).translation() for body in bodies]
    return origins


def limit_distances(plant, q: np.ndarray) -> np.ndarray:
    """The smallest distance [rad] of any joint to its limit at each configuration q (N, nq)."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return np.minimum(q - lower, upper - q).min(axis=1)


REDUNDANT_CENTERING_GAIN = 1.0  # 1/s: how fast a redundant robot's extra freedom brings its joints back to the start


def redundant(plant) -> bool:
    """Whether the robot has more joints than the camera's 6 degrees of freedom need."""
    return plant.num_positions() > 6


def joint_middle(plant) -> np.ndarray:
    """The middle of each joint's range [rad]; 0 for a joint without limits."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return np.where(np.isfinite(lower) & np.isfinite(upper), 0.5 * (lower + upper), 0.0)


def half_ranges(plant) -> np.ndarray:
    """Half of each joint's range [rad]; pi for a joint without limits."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return np.where(np.isfinite(upper - lower), 0.5 * (upper - lower), np.pi)


def wrapped_near(plant, q: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """q [rad] with each revolute joint whose range spans more than a turn moved by whole
    turns as near `reference` (default: the middle of its range) as its limits allow:
    the same arm pose."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    reference = joint_middle(plant) if reference is None else reference
    q = np.array(q, dtype=float)
    for joint in (plant.get_joint(j) for j in plant.GetJointIndices()):
        if joint.type_name() != "revolute" or joint.num_positions() != 1:
            continue
        i = joint.position_start()
        if not upper[i] - lower[i] > 2.0 * np.pi:
            continue
        turns = np.arange(np.ceil((lower[i] - q[i]) / (2 * np.pi)), np.floor((upper[i] - q[i]) / (2 * np.pi)) + 1)
        if len(turns):
            q[i] += 2.0 * np.pi * turns[np.argmin(np.abs(q[i] + 2.0 * np.pi * turns - reference[i]))]
    return q


def camera_jacobian(plant, context, camera_frame) -> np.ndarray:
    """The camera frame C's spatial velocity Jacobian (6, nv): [omega; v] of C in W
    [rad/s; m/s] per unit of joint velocity."""
    return plant.CalcJacobianSpatialVelocity(
        context, JacobianWrtVariable.kV, camera_frame, np.zeros(3), plant.world_frame(), plant.world_frame()
    )


def reach(plant, camera_frame) -> float:
    """The arm's reach [m]: from its base (robot.base_body) to the camera at q = 0."""
    context = plant.CreateDefaultContext()
    base = base_body(plant, camera_frame.body().model_instance())
    return float(
        np.linalg.norm(
            camera_frame.CalcPoseInWorld(context).translation() - base.EvalPoseInWorld(context).translation()
        )
    )


@numba.njit(cache=CACHE_KERNELS)
def manipulability(J: np.ndarray, reach: float) -> float:
    """The camera's manipulability: the smallest singular value of its spatial velocity
    Jacobian J (6, nv), [omega; v] per unit joint velocity, its translation rows over the
    arm's reach [m] (so that both parts are per radian): the speed of its slowest
    direction at unit joint speed, 0 at a singularity."""
    scaled = J.copy()
    scaled[3:] /= reach
    if scaled.shape[1] < 6:
        return 0.0
    return np.sqrt(max(np.linalg.eigvalsh(scaled @ scaled.T)[0], 0.0))  # the SVD's, at half the cost


def diff_ik_parameters(plant, period: float, q_nominal: np.ndarray) -> DifferentialInverseKinematicsParameters:
    """Drake's differential IK parameters with the robot's joint position and velocity
    limits. A redundant robot (more than 6 joints) uses its extra freedom, in the null
    space of the camera's motion, to draw its joints toward q_nominal [rad] (its start,
    chosen with room: the middle of the ranges is often a singularity, a straight wrist
    or elbow)."""
    nq = plant.num_positions()
    params = DifferentialInverseKinematicsParameters(nq, plant.num_velocities())
    params.set_time_step(period)
    params.set_joint_position_limits((plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()))
    params.set_joint_velocity_limits((plant.GetVelocityLowerLimits(), plant.GetVelocityUpperLimits()))
    gain = REDUNDANT_CENTERING_GAIN if redundant(plant) else 0.0
    params.set_nominal_joint_position(np.asarray(q_nominal, dtype=float))
    params.set_joint_centering_gain(gain * np.eye(nq))
    return params


# Following: the camera's achieved motion over a tick departs from the plan when it is
# farther from the twists the differential IK planned for that tick and the one before
# (between which a lagging arm moves) than this fraction of their speed, plus a floor.
FOLLOW_TOLERANCE = 0.5
FOLLOW_FLOOR = np.array((0.01, 0.002))  # rad/s, m/s
# Near a singularity (manipulability below SLOW_MANIPULABILITY) the twist is scaled by
# the manipulability over it, its direction kept; below STOP_MANIPULABILITY the arm stops.
SLOW_MANIPULABILITY = 0.1
STOP_MANIPULABILITY = 0.005


@numba.njit(cache=CACHE_KERNELS)
def follows(achieved: np.ndarray, planned: np.ndarray, planned_before: np.ndarray) -> bool:
    """Whether a camera's achieved twist over a tick [omega; v] (frame C) [rad/s; m/s] is
    within FOLLOW_TOLERANCE (and FOLLOW_FLOOR) of the segment from the twist planned for
    the tick before to the one planned for this tick, its rotation and translation each."""
    for part in range(2):
        a, b, x = (
            planned_before[3 * part : 3 * part + 3],
            planned[3 * part : 3 * part + 3],
            achieved[3 * part : 3 * part + 3],
        )
        d = b - a
        dd = d @ d
        s = min(max((x - a) @ d / dd, 0.0), 1.0) if dd > 0.0 else 0.0
        allowed = FOLLOW_TOLERANCE * max(np.linalg.norm(a), np.linalg.norm(b)) + FOLLOW_FLOOR[part]
        if np.linalg.norm(x - (a + s * d)) > allowed:
            return False
    return True


@numba.njit(cache=CACHE_KERNELS)
def world_twist(J: np.ndarray, R_WC: np.ndarray, twist: np.ndarray, reach: float):
    """(the manipulability, the twist to ask of the differential IK): the commanded
    camera twist [omega; v] (frame C) [rad/s; m/s] scaled down as the manipulability of J
    (6, nv) falls below SLOW_MANIPULABILITY (its direction kept) and expressed in W."""
    room = manipulability(J, reach)
    scaled = min(room / SLOW_MANIPULABILITY, 1.0) * twist
    V_WC = np.empty(6)
    V_WC[:3], V_WC[3:] = R_WC @ scaled[:3], R_WC @ scaled[3:]
    return room, V_WC


@numba.njit(cache=CACHE_KERNELS)
def camera_twist(J: np.ndarray, qdot: np.ndarray, R_WC: np.ndarray) -> np.ndarray:
    """The camera twist [omega; v] (frame C) [rad/s; m/s] that joint velocities qdot make
    through the spatial velocity Jacobian J (6, nv) (W)."""
    V_WC = J @ qdot
    twist = np.empty(6)
    twist[:3], twist[3:] = R_WC.T @ V_WC[:3], R_WC.T @ V_WC[3:]
    return twist


@numba.njit(cache=CACHE_KERNELS)
def measured_motion(measured: np.ndarray, pose_WT: np.ndarray, X_TC: np.ndarray, planned: np.ndarray, elapsed: float):
    """(the model camera's pose [R_WC | p_WC] (12), its achieved twist [omega; v] (frame C)
    [rad/s; m/s] over `elapsed` [s], whether that twist follows the plan): from the last
    tick's `measured` [its pose (12), the achieved twist (6) and the planned twist (6)
    then], the true camera's pose now (pose_WT, 12, the rows of [R_WT | p_WT]), the model
    camera in the true camera's frame (X_TC, (3, 4)) and the twist planned now."""
    X_WT = pose_WT.reshape(3, 4)
    pose = np.empty((3, 4))
    for i in range(3):
        for j in range(4):
            pose[i, j] = X_WT[i, 0] * X_TC[0, j] + X_WT[i, 1] * X_TC[1, j] + X_WT[i, 2] * X_TC[2, j]
        pose[i, 3] += X_WT[i, 3]
    achieved = body_twist(measured[:12].reshape(3, 4), pose, elapsed)
    return pose.ravel(), achieved, follows(achieved, planned, measured[18:])


_OK = float(CarrierStatus.OK)
_FOUND = DifferentialInverseKinematicsStatus.kSolutionFound


class CameraTwistToJoints(LeafSystem):
    """Differential IK from the commanded camera twist to commanded joint positions, and
    the camera's achieved motion measured back.

    Inputs ``twist`` (6): [omega; v] of the camera frame C, expressed in C, held between
    control ticks; ``camera_pose`` (12): the true camera frame T's pose measured in the
    simulated plant, the rows of [R_WT | p_WT]. Every `period`, at the tick: qdot from
    DoDifferentialInverseKinematics at q_k, with the joint position and velocity limits,
    for the twist scaled down as the manipulability falls below SLOW_MANIPULABILITY (the
    direction kept; Drake's QP keeps it too).
    Outputs ``desired_state`` (2 nq): [q; qdot] with q = q_k + (t - t_k) qdot;
    ``achieved_twist`` (6): the constant twist that moved the model's camera frame C
    (X_TC from T) from its pose at the last tick to now; ``status`` (1): a
    CarrierStatus, not OK from the tick at which the IK cannot follow (a joint limit, a
    singularity) or the achieved motion departs from the plan (follows). Once it is not
    OK, qdot stays zero: the arm stops.

    `plant` is a plant holding only the arm (a control plant); `camera_frame` is its
    model of the camera frame.
    """

    def __init__(self, plant, camera_frame, q_initial: np.ndarray, period: float, X_TC: RigidTransform):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._frame = camera_frame
        self._params = diff_ik_parameters(plant, period, q_initial)
        nv = plant.num_velocities()
        self._v_zero = np.zeros(nv)  # the IK plans from rest, as its plant overload does
        self._stopped = (self._v_zero, np.zeros(6))  # qdot and the planned twist once stopped
        nq = plant.num_positions()
        q_initial = np.asarray(q_initial, dtype=float)
        plant.SetPositions(self._plant_context, q_initial)
        self._reach = reach(plant, camera_frame)
        self._X_TC = np.ascontiguousarray(X_TC.GetAsMatrix34())
        self._twist = self.DeclareVectorInputPort("twist", 6)
        self._camera_pose = self.DeclareVectorInputPort("camera_pose", 12)
        # At the last tick: its time t_k, the status, the commanded positions q_k (nq); the
        # model camera's pose measured (12), the twist achieved over the tick before it
        # (6) and the twist planned for that tick (6): the last 24 are `measured`.
        pose = camera_frame.CalcPoseInWorld(self._plant_context).GetAsMatrix34().ravel()
        self._q, self._measured = slice(2, 2 + nq), slice(2 + nq, 26 + nq)
        self._x = int(self.DeclareDiscreteState(np.concatenate(([0.0, _OK], q_initial, pose, np.zeros(12)))))
        # The kernels a tick calls, compiled (on a first run) now, outside the simulation,
        # where an interrupt would wait for the compile to end.
        J = camera_jacobian(plant, self._plant_context, camera_frame)
        R_WC = camera_frame.CalcRotationMatrixInWorld(self._plant_context).matrix()
        world_twist(J, R_WC, np.zeros(6), 1.0)
        camera_twist(J, np.zeros(nv), R_WC)
        measured_motion(np.concatenate((pose, np.zeros(12))), pose.copy(), self._X_TC, np.zeros(6), period)
        self._joint_velocity = declare_cache(
            self, "joint velocity", self._solve, {self._twist.ticket(), self.xd_ticket()}
        )
        following = {self._twist.ticket(), self._camera_pose.ticket(), self.xd_ticket(), self.time_ticket()}
        self._following = declare_cache(self, "following", self._follow, following)
        self.DeclareVectorOutputPort("desired_state", 2 * nq, self._calc_desired_state)
        self.DeclareVectorOutputPort("achieved_twist", 6, self._calc_achieved)
        self.DeclareVectorOutputPort("status", 1, self._calc_status)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _solve(self, context):
        """(qdot, status, the camera twist planned [omega; v] in C) for the held twist at
        q_k; zero once the arm has stopped."""
        x = context.get_discrete_state(self._x).value()
        if x[1] != _OK:
            return self._stopped[0], CarrierStatus(int(x[1])), self._stopped[1]
        q = x[self._q]
        self._plant.SetPositions(self._plant_context, q)
        J = camera_jacobian(self._plant, self._plant_context, self._frame)
        R_WC = self._frame.CalcRotationMatrixInWorld(self._plant_context).matrix()
        room, V_WC = world_twist(J, R_WC, self._twist.Eval(context), self._reach)
        if room < STOP_MANIPULABILITY:
            return self._stopped[0], CarrierStatus.SINGULAR, self._stopped[1]
        # The overload that takes J: the plant's overload would compute it again.
        result = DoDifferentialInverseKinematics(q, self._v_zero, V_WC, J, self._params)
        if result.status != _FOUND:
            return self._stopped[0], _STATUS[result.status], self._stopped[1]
        qdot = np.asarray(result.joint_velocities, dtype=float).ravel()
        return qdot, CarrierStatus.OK, camera_twist(J, qdot, R_WC)

    def _commanded(self, context, x, qdot) -> np.ndarray:
        """The commanded positions now [rad]: q_k moved by qdot since t_k."""
        return x[self._q] + (context.get_time() - x[0]) * qdot

    def _calc_desired_state(self, context, output):
        qdot = self._joint_velocity.Eval(context)[0]
        output.SetFromVector(
            np.concatenate((self._commanded(context, context.get_discrete_state(self._x).value(), qdot), qdot))
        )

    def _follow(self, context):
        """(the achieved twist since the last tick, at the tick itself over the tick before;
        the status now; the model camera's pose now)."""
        x = context.get_discrete_state(self._x).value()
        measured = x[self._measured].copy()  # writable: the kernels compiled
        _, status, planned = self._joint_velocity.Eval(context)
        elapsed = context.get_time() - x[0]
        if elapsed <= 1e-9:
            return measured[12:18].copy(), status, measured[:12]
        pose, achieved, on_plan = measured_motion(
            measured, self._camera_pose.Eval(context), self._X_TC, planned, elapsed
        )
        if status == CarrierStatus.OK and not on_plan:
            status = CarrierStatus.DEPARTED
        return achieved, status, pose

    def _calc_achieved(self, context, output):
        output.SetFromVector(self._following.Eval(context)[0])

    def _calc_status(self, context, output):
        output.SetFromVector([float(self._following.Eval(context)[1])])

    def _update(self, context, state):
        x = context.get_discrete_state(self._x).value()
        qdot, _, planned = self._joint_velocity.Eval(context)
        achieved, status, pose = self._following.Eval(context)
        now = (context.get_time(), float(status))
        state.set_value(self._x, np.concatenate((now, self._commanded(context, x, qdot), pose, achieved, planned)))
