"""LeafSystems that put the servo's camera on the arm's flange.

In the arm diagram the plant's world frame W is the desired camera frame (the servo's
world frame), so the camera pose read from the plant is directly the servo's X_WC.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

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


def achieved_twists(plant, camera_frame, states: np.ndarray) -> np.ndarray:
    """The twists [omega; v] of the camera frame C, expressed in C [rad/s; m/s] (N, 6), at
    the robot's states [q; v] (N, nq + nv), by the kinematics of `plant` (a control plant:
    the robot alone). A run's achieved twists, from its logged states."""
    context = plant.CreateDefaultContext()
    twists = np.empty((len(states), 6))
    for k, state in enumerate(states):
        plant.SetPositionsAndVelocities(context, state)
        V_WC = camera_frame.CalcSpatialVelocityInWorld(context).get_coeffs()  # [w; v] in W
        R_WC = camera_frame.CalcRotationMatrixInWorld(context).matrix()
        twists[k] = (V_WC.reshape(2, 3) @ R_WC).ravel()  # each part by R_CW
    return twists


REDUNDANT_CENTERING_GAIN = 1.0  # 1/s: how fast a redundant robot's extra freedom recentres its joints


def redundant(plant) -> bool:
    """Whether the robot has more joints than the camera's 6 degrees of freedom need."""
    return plant.num_positions() > 6


def joint_middle(plant) -> np.ndarray:
    """The middle of each joint's range [rad]; 0 for a joint without limits."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return np.where(np.isfinite(lower) & np.isfinite(upper), 0.5 * (lower + upper), 0.0)


def diff_ik_parameters(plant, period: float) -> DifferentialInverseKinematicsParameters:
    """Drake's differential IK parameters with the robot's joint position and velocity
    limits. A redundant robot (more than 6 joints) uses its extra freedom, in the null
    space of the camera's motion, to draw its joints toward the middle of their ranges."""
    nq = plant.num_positions()
    params = DifferentialInverseKinematicsParameters(nq, plant.num_velocities())
    params.set_time_step(period)
    params.set_joint_position_limits((plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()))
    params.set_joint_velocity_limits((plant.GetVelocityLowerLimits(), plant.GetVelocityUpperLimits()))
    gain = REDUNDANT_CENTERING_GAIN if redundant(plant) else 0.0
    params.set_nominal_joint_position(joint_middle(plant))
    params.set_joint_centering_gain(gain * np.eye(nq))
    return params


class CameraTwistToJoints(LeafSystem):
    """Differential IK from the commanded camera twist to commanded joint positions.

    Input ``twist`` (6): [omega; v] of the camera frame C, expressed in C, held between
    control ticks. Discrete state, updated every `period`: the commanded positions q_k
    at the last tick and the CarrierStatus. Outputs ``desired_state`` (2 nq): [q; qdot]
    with q = q_k + (t - t_k) qdot, and ``status`` (1). qdot comes from
    DoDifferentialInverseKinematics at q_k, with the joint position and velocity limits;
    once it cannot follow (a singularity, a joint limit) qdot stays zero: the arm stops.

    `plant` is a plant holding only the arm (a control plant).
    """

    def __init__(self, plant, camera_frame, q_initial: np.ndarray, period: float):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._frame = camera_frame
        self._params = diff_ik_parameters(plant, period)
        nq = plant.num_positions()
        twist = self.DeclareVectorInputPort("twist", 6)
        # [t_k, q_k]: the time of the last tick and the commanded positions then.
        tick = self.DeclareDiscreteState(np.concatenate(([0.0], np.asarray(q_initial, dtype=float))))
        status = self.DeclareDiscreteState(BasicVector([float(CarrierStatus.OK)]))
        self._tick, self._status = int(tick), int(status)  # ints, which pydrake takes fastest
        self._joint_velocity = declare_cache(self, "joint velocity", self._solve, {twist.ticket(), self.xd_ticket()})
        self.DeclareVectorOutputPort("desired_state", 2 * nq, self._calc_desired_state)
        self.DeclareStateOutputPort("status", status)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _solve(self, context):
        """(qdot, status) for the held twist at q_k; zero once the arm has stopped."""
        status = CarrierStatus(int(context.get_discrete_state(self._status).GetAtIndex(0)))
        if status != CarrierStatus.OK:
            return np.zeros(self._plant.num_velocities()), status
        self._plant.SetPositions(self._plant_context, context.get_discrete_state(self._tick).value()[1:])
        R_WC = self._frame.CalcRotationMatrixInWorld(self._plant_context).matrix()
        V_WC = (self.get_input_port().Eval(context).reshape(2, 3) @ R_WC.T).ravel()  # [w; v] in W
        result = DoDifferentialInverseKinematics(self._plant, self._plant_context, V_WC, self._frame, self._params)
        status = _STATUS[result.status]
        if status != CarrierStatus.OK:
            return np.zeros(self._plant.num_velocities()), status
        return np.asarray(result.joint_velocities, dtype=float).ravel(), status

    def _calc_desired_state(self, context, output):
        tick = context.get_discrete_state(self._tick).value()  # [t_k, q_k]
        qdot, _ = self._joint_velocity.Eval(context)
        output.SetFromVector(np.concatenate((tick[1:] + (context.get_time() - tick[0]) * qdot, qdot)))

    def _update(self, context, state):
        tick = context.get_discrete_state(self._tick).value()
        qdot, status = self._joint_velocity.Eval(context)
        t = context.get_time()
        state.set_value(self._tick, np.concatenate(([t], tick[1:] + (t - tick[0]) * qdot)))
        state.set_value(self._status, np.array([float(status)]))
