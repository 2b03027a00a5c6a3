"""The free-flying camera of the paper's simulations: moved exactly by the commanded twist."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import FrameId, FramePoseVector, GeometryFrame, SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_vs.carriers import Carrier, upright
from drake_vs.carriers.renderer import add_renderer
from drake_vs.carriers.rendering import marker_instance, markers
from drake_vs.core.motion import moved_matrix34
from drake_vs.results.trajectory import CarrierStatus
from drake_vs.scenario.quantities import initial_pose
from drake_vs.scenario.schema import DEFAULT_GRAVITY, Scenario


class FreeFlyingCamera(LeafSystem):
    """A camera moved exactly by the twist held on its input.

    Input ``twist`` (6), [omega; v] in frame C, piecewise constant with the controller's
    period. Outputs at any time, the pose at the last update moved by the held twist
    since then: ``pose`` (12), X_WC as the rows of [R_WC | p_WC] (for vector loggers and
    the analytic camera), and ``X_WC`` (RigidTransform), the same pose; and
    ``achieved_twist`` (6), the held twist: the camera does exactly what it is told.
    Discrete state: [t_last, pose at t_last (12)].
    """

    def __init__(self, X_WC_initial: RigidTransform, period: float):
        super().__init__()
        self._twist = self.DeclareVectorInputPort("twist", 6)
        self.DeclareDiscreteState(np.concatenate(([0.0], X_WC_initial.GetAsMatrix34().ravel())))
        self._pose = self.DeclareVectorOutputPort("pose", 12, self._calc_pose)
        self.DeclareAbstractOutputPort("X_WC", lambda: AbstractValue.Make(RigidTransform()), self._calc_X_WC)
        self.DeclareVectorOutputPort("achieved_twist", 6, self._calc_achieved)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _calc_pose(self, context, output):
        x = context.get_discrete_state_vector().value()
        X_WC = moved_matrix34(x[1:].reshape(3, 4), self._twist.Eval(context), context.get_time() - x[0])
        output.SetFromVector(X_WC.ravel())

    def _calc_achieved(self, context, output):
        output.SetFromVector(self._twist.Eval(context))

    def _calc_X_WC(self, context, output):
        output.set_value(RigidTransform(self._pose.Eval(context).reshape(3, 4)))

    def _update(self, context, state):
        state.set_value(0, np.concatenate(([context.get_time()], self._pose.Eval(context))))


class CameraFramePose(LeafSystem):
    """Input ``X_WC`` (RigidTransform); output ``frame_pose``: a scene graph's FramePoseVector
    placing its camera frame there."""

    def __init__(self, frame: FrameId):
        super().__init__()
        self._frame = frame
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort("frame_pose", lambda: AbstractValue.Make(FramePoseVector()), self._calc)

    def _calc(self, context, output):
        poses = FramePoseVector()
        poses.set_value(self._frame, self._X_WC.Eval(context))
        output.set_value(poses)


def free_flying_carrier(scenario: Scenario, *, period: float) -> Carrier:
    """The free-flying camera at the scenario's initial_camera, updated every `period` [s];
    always OK. For a rendered camera it carries a scene graph: the target's markers, and
    a frame at the camera to mount the sensor on."""
    builder = DiagramBuilder()
    camera = builder.AddNamedSystem("camera", FreeFlyingCamera(initial_pose(scenario), period))
    status = builder.AddNamedSystem("status", ConstantVectorSource([float(CarrierStatus.OK)]))
    builder.ExportInput(camera.GetInputPort("twist"), "twist")
    builder.ExportOutput(camera.GetOutputPort("X_WC"), "X_WC")
    builder.ExportOutput(camera.GetOutputPort("pose"), "pose")
    builder.ExportOutput(camera.GetOutputPort("achieved_twist"), "achieved_twist")
    builder.ExportOutput(status.get_output_port(), "status")
    mount = None
    if scenario.camera.measurement == "rendered":
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        add_renderer(scene_graph, scenario)
        source = scene_graph.RegisterSource("free_flying_camera")
        frame = scene_graph.RegisterFrame(source, GeometryFrame("camera"))
        for label, marker in enumerate(markers(scenario), start=1):
            scene_graph.RegisterAnchoredGeometry(source, marker_instance(*marker, label))
        frame_pose = builder.AddNamedSystem("camera_frame_pose", CameraFramePose(frame))
        builder.Connect(camera.GetOutputPort("X_WC"), frame_pose.get_input_port())
        builder.Connect(frame_pose.get_output_port(), scene_graph.get_source_pose_port(source))
        builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
        mount = (frame, RigidTransform())
    diagram = builder.Build()
    diagram.set_name("free_flying_camera")
    return Carrier(
        diagram, logged=(), record=lambda rows, status: None, X_UW=upright(DEFAULT_GRAVITY), camera_mount=mount
    )
