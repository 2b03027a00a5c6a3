"""The rendered camera: Drake renders the scene (RgbdSensor, RenderEngineVtk), and a
detector finds the target's markers, giving the same ``measurement`` port as the
analytic CameraProjection, so that nothing downstream changes."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import FrameId
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.sensors import ImageRgba8U, RgbdSensor

from drake_vs.core.detection import detect_markers
from drake_vs.scenario.quantities import render_config, target_points
from drake_vs.scenario.schema import Scenario


class MarkerDetector(LeafSystem):
    """Input ``color_image`` (ImageRgba8U); output ``detections`` (3n): the n markers
    found in it (core.detection.detect_markers), one Python callback per image. `image`
    is the last image it looked at (the simulation's own, valid until the next one)."""

    def __init__(self, n: int):
        super().__init__()
        self._n = n
        self._image = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(ImageRgba8U()))
        self.DeclareVectorOutputPort("detections", 3 * n, self._detect)
        self.image: ImageRgba8U | None = None

    def _detect(self, context, output):
        self.image = self._image.Eval(context)
        output.SetFromVector(detect_markers(self.image.data, self._n))


class FrameKeeper(LeafSystem):
    """Input ``color_image``; keeps a copy of the image at the first tick (every `period`
    seconds) at or after each of `times` [s], in `frames` as (time [s], RGB (H, W, 3))."""

    def __init__(self, times, period: float):
        super().__init__()
        self._image = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(ImageRgba8U()))
        self._times = sorted(times)
        self.frames: list[tuple[float, np.ndarray]] = []
        self.DeclarePeriodicPublishEvent(period, 0.0, self._keep)

    def _keep(self, context):
        t = context.get_time()
        if len(self.frames) < len(self._times) and t >= self._times[len(self.frames)] - 1e-9:
            self.frames.append((t, self._image.Eval(context).data[..., :3].copy()))


def add_rendered_camera(
    builder: DiagramBuilder,
    scenario: Scenario,
    mount: tuple[FrameId, RigidTransform],
    query_object: OutputPort,
    keep_times,
    period: float,
) -> tuple[OutputPort, FrameKeeper]:
    """The sensor on the carrier's camera mount (frame P, X_PC), rendering the carrier's
    scene graph through query_object, and its detector; returns the detector's
    ``detections`` port and a FrameKeeper of the images at keep_times [s]."""
    color, depth = render_config(scenario).MakeCameras()
    frame, X_PC = mount
    sensor = builder.AddNamedSystem("rendered_camera", RgbdSensor(frame, X_PC, color, depth))
    builder.Connect(query_object, sensor.query_object_input_port())
    detector = builder.AddNamedSystem("marker_detector", MarkerDetector(len(target_points(scenario))))
    builder.Connect(sensor.color_image_output_port(), detector.get_input_port())
    keeper = builder.AddNamedSystem("frame_keeper", FrameKeeper(keep_times, period))
    builder.Connect(sensor.color_image_output_port(), keeper.get_input_port())
    return detector.GetOutputPort("detections"), keeper
