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

    Inputs ``body_poses`` and ``body_spatial_velocities`` (the plant's outputs).
    Outputs ``X_WC`` (RigidTransform); ``pose`` (12), the same pose as the rows of
    [R_WC | p_WC]; and ``twist`` (6): the achieved [omega; v] of frame C, expressed in C
    [rad/s; m/s].
    """

    def __init__(self, plant, camera_frame):
        super().__init__()
        self._body_index = int(camera_frame.body().index())
        self._X_BC = camera_frame.GetFixedPoseInBodyFrame()
        poses = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", plant.get_body_spatial_velocities_output_port().Allocate()
        )
        self.DeclareAbstractOutputPort(
            "X_WC",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_pose,
            prerequisites_of_calc={poses.ticket()},
        )
        self.DeclareVectorOutputPort("pose", 12, self._calc_pose_vector, prerequisites_of_calc={poses.ticket()})
        self.DeclareVectorOutputPort(
            "twist", 6, self._calc_twist, prerequisites_of_calc={poses.ticket(), velocities.ticket()}
        )

    def _pose(self, context) -> RigidTransform:
        X_WB = self.get_input_port(0).Eval(context)[self._body_index]
        return X_WB @ self._X_BC

    def _calc_pose(self, context, output):
        output.set_value(self._pose(context))

    def _calc_pose_vector(self, context, output):
        output.SetFromVector(self._pose(context).GetAsMatrix34().ravel())

    def _calc_twist(self, context, output):
        X_WB = self.get_input_port(0).Eval(context)[self._body_index]
        V_WB = self.get_input_port(1).Eval(context)[self._body_index]
        V_WC = V_WB.Shift(X_WB.rotation() @ self._X_BC.translation()).get_coeffs()  # [w; v] in W
        R_WC = (X_WB.rotation() @ self._X_BC.rotation()).matrix()
        output.SetFromVector((V_WC.reshape(2, 3) @ R_WC).ravel())  # each part by R_CW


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
        self._tick, self._status = tick, status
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
        t_k, *q_k = context.get_discrete_state(self._tick).value()
        qdot, _ = self._joint_velocity.Eval(context)
        output.SetFromVector(np.concatenate((np.asarray(q_k) + (context.get_time() - t_k) * qdot, qdot)))

    def _update(self, context, state):
        t_k, *q_k = context.get_discrete_state(self._tick).value()
        qdot, status = self._joint_velocity.Eval(context)
        t = context.get_time()
        state.get_mutable_vector(self._tick).SetFromVector(np.concatenate(([t], np.asarray(q_k) + (t - t_k) * qdot)))
        state.get_mutable_vector(self._status).SetAtIndex(0, float(status))
