"""Meshcat view of a servo run: the camera's frustum and image, and its trail.

The camera's image is drawn on the frustum's image plane, in the camera frame: the
image border, the inner edges of bands A2 and A1, the desired points (green) and the
measured points (orange), so that the field-of-view constraint can be seen. All of it
moves with the camera through animatable transforms, so a recording replays it.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_vs.core.camera import STAMP, frame_stamp, normalize, split_measurement
from drake_vs.scenario.quantities import desired_view, image_bands, target_points, true_intrinsics
from drake_vs.scenario.schema import Scenario

ROOT = "/drake/servo"
CAMERA = f"{ROOT}/camera"
FRUSTUM_COLOR = Rgba(0.1, 0.3, 0.9, 1.0)
BAND_COLOR = Rgba(0.5, 0.5, 0.5, 1.0)
DESIRED_COLOR = Rgba(0.1, 0.7, 0.2, 1.0)
MEASURED_COLOR = Rgba(1.0, 0.5, 0.0, 1.0)
TARGET_COLOR = Rgba(0.9, 0.1, 0.1, 1.0)
TRAIL_COLOR = Rgba(0.2, 0.2, 0.2, 1.0)


def _rectangle(x0, y0, x1, y1, depth):
    return np.array([[x0, y0, depth], [x1, y0, depth], [x1, y1, depth], [x0, y1, depth], [x0, y0, depth]]).T


class ServoView(LeafSystem):
    """Draws the camera and its image in Meshcat every `period` seconds.

    Inputs ``X_WC`` (RigidTransform) and ``measurement`` (measurement_size: 3n +
    camera.STAMP, the frame as the controller receives it, the last one that arrived
    staying drawn; or 3n detections, a frame at every tick). The image plane is drawn
    `image_depth` metres ahead of the camera.
    """

    def __init__(
        self,
        meshcat: Meshcat,
        scenario: Scenario,
        image_depth: float,
        draw_target: bool,
        period: float,
        measurement_size: int,
    ):
        super().__init__()
        self._meshcat = meshcat
        self._K_inv = np.linalg.inv(true_intrinsics(scenario))
        self._depth = image_depth
        self._stamped = measurement_size == 3 * len(target_points(scenario)) + STAMP
        self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorInputPort("measurement", measurement_size)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._draw)
        self._trail = []
        self._draw_static(scenario, draw_target)

    def _plane(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) as points (n, 3) on the drawn image plane, camera frame [m]."""
        return self._depth * np.column_stack((normalize(pixels, self._K_inv), np.ones(len(pixels))))

    def _draw_static(self, scenario: Scenario, draw_target: bool) -> None:
        m, bands = self._meshcat, image_bands(scenario)
        d, width, height = self._depth, bands.width, bands.height
        corners = self._plane(np.array([[0, 0], [width, 0], [width, height], [0, height]], float))
        m.SetLineSegments(f"{CAMERA}/frustum", np.zeros((3, 4)), corners.T, 2.0, FRUSTUM_COLOR)
        for name, inset, color in (
            ("border", 0.0, FRUSTUM_COLOR),
            ("outer_band", bands.outer, BAND_COLOR),
            ("inner_band", bands.a0_edge, BAND_COLOR),
        ):
            (x0, y0, _), (x1, y1, _) = self._plane(np.array([[inset, inset], [width - inset, height - inset]]))
            m.SetLine(f"{CAMERA}/image/{name}", _rectangle(x0, y0, x1, y1, d), 2.0, color)
        radius = 0.02 * d
        for i, p in enumerate(self._plane(desired_view(scenario))):
            m.SetObject(f"{CAMERA}/image/desired/{i}", Sphere(radius), DESIRED_COLOR)
            m.SetTransform(f"{CAMERA}/image/desired/{i}", RigidTransform(p))
            m.SetObject(f"{CAMERA}/image/measured/{i}", Sphere(1.3 * radius), MEASURED_COLOR)
        if draw_target:
            for i, p in enumerate(target_points(scenario)):
                m.SetObject(f"{ROOT}/target/{i}", Sphere(0.02 * d), TARGET_COLOR)
                m.SetTransform(f"{ROOT}/target/{i}", RigidTransform(p))

    def _draw(self, context) -> None:
        t = context.get_time()
        X_WC = self.get_input_port(0).Eval(context)
        measurement = self.get_input_port(1).Eval(context)
        pixels, visible = split_measurement(measurement)
        self._meshcat.SetTransform(CAMERA, X_WC, t)
        arrived = frame_stamp(measurement)[1] if self._stamped else True
        for i, (p, seen) in enumerate(zip(self._plane(pixels), visible, strict=True)):
            if not arrived:
                break  # no new frame: the last one stays
            path = f"{CAMERA}/image/measured/{i}"
            self._meshcat.SetProperty(path, "visible", bool(seen), t)
            if seen:
                self._meshcat.SetTransform(path, RigidTransform(p), t)
        self._trail.append(X_WC.translation())
        if len(self._trail) > 1:
            self._meshcat.SetLine(f"{ROOT}/trail", np.array(self._trail).T, 2.0, TRAIL_COLOR)
