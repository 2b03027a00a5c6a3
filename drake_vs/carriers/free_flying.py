"""The free-flying camera of the paper's simulations: moved exactly by the commanded twist."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_vs.carriers import Carrier, upright
from drake_vs.core.motion import moved_matrix34
from drake_vs.results.trajectory import CarrierStatus
from drake_vs.scenario.schema import DEFAULT_GRAVITY, Scenario


class FreeFlyingCamera(LeafSystem):
    """A camera moved exactly by the twist held on its input.

    Input ``twist`` (6), [omega; v] in frame C, piecewise constant with the controller's
    period. Output ``X_WC`` at any time: the pose at the last update, moved by the
    held twist since then. Discrete state: [t_last, [R_WC | p_WC] (12, row-major)].
    """

    def __init__(self, X_WC_initial: RigidTransform, period: float):
        super().__init__()
        self._twist = self.DeclareVectorInputPort("twist", 6)
        self.DeclareDiscreteState(self._pack(0.0, X_WC_initial))
        self._X_WC = self.DeclareAbstractOutputPort(
            "X_WC", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    @staticmethod
    def _pack(t: float, X_WC: RigidTransform) -> np.ndarray:
        return np.concatenate(([t], X_WC.GetAsMatrix34().ravel()))

    def _calc_pose(self, context, output):
        x = context.get_discrete_state_vector().value()
        X_WC = moved_matrix34(x[1:].reshape(3, 4), self._twist.Eval(context), context.get_time() - x[0])
        output.set_value(RigidTransform(X_WC))

    def _update(self, context, state):
        X_WC = self._X_WC.Eval(context)
        state.get_mutable_vector().SetFromVector(self._pack(context.get_time(), X_WC))


def free_flying_carrier(scenario: Scenario, *, period: float) -> Carrier:
    """The free-flying camera at the scenario's initial_camera, updated every `period` [s]; always OK."""
    builder = DiagramBuilder()
    camera = builder.AddNamedSystem("camera", FreeFlyingCamera(scenario.X_WC_initial(), period))
    status = builder.AddNamedSystem("status", ConstantVectorSource([float(CarrierStatus.OK)]))
    builder.ExportInput(camera.GetInputPort("twist"), "twist")
    builder.ExportOutput(camera.GetOutputPort("X_WC"), "X_WC")
    builder.ExportOutput(status.get_output_port(), "status")
    diagram = builder.Build()
    diagram.set_name("free_flying_camera")
    return Carrier(diagram, logged=(), record=lambda rows, status: None, X_UW=upright(DEFAULT_GRAVITY))
