"""Meshcat view of a servo run: the camera's frustum and image, both camera poses, the
target, and the camera's trail.

The camera's image is drawn on the frustum's image plane, in the camera frame: the
image border, the inner edges of bands A2 and A1, the desired points (green) and the
measured points (orange), so that the field-of-view constraint can be seen. All of it
moves with the camera through animatable transforms, and the trail grows through
animatable visibility, so a recording replays it. The desired camera pose (green) and
the initial one (grey) stay drawn; the view is framed on the target and both poses, on a
plain background (no grid, axes or backdrop).
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Cylinder, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_vs.carriers import upright
from drake_vs.core.camera import STAMP, frame_stamp, normalize, split_measurement
from drake_vs.scenario.quantities import desired_view, image_bands, initial_pose, target_points, true_intrinsics
from drake_vs.scenario.schema import DEFAULT_GRAVITY, Scenario

ROOT = "/drake/servo"
CAMERA = f"{ROOT}/camera"
FRUSTUM_COLOR = Rgba(0.1, 0.3, 0.9, 1.0)
BAND_COLOR = Rgba(0.5, 0.5, 0.5, 1.0)
DESIRED_COLOR = Rgba(0.1, 0.7, 0.2, 1.0)
INITIAL_COLOR = Rgba(0.55, 0.55, 0.55, 1.0)
MEASURED_COLOR = Rgba(1.0, 0.5, 0.0, 1.0)
TARGET_COLOR = Rgba(0.9, 0.1, 0.1, 1.0)
HALO_COLOR = Rgba(0.9, 0.1, 0.1, 0.35)  # around markers the scene draws itself
TRAIL_COLOR = Rgba(0.15, 0.15, 0.15, 1.0)
HIDDEN = ("/Grid", "/Axes", "/Background")  # Meshcat's own scene, which would hide the servo's
# Sizes as fractions of the scene's radius (the sphere around the target and both poses).
TARGET_SIZE = 0.025  # a target point's radius
TRAIL_SIZE = 0.004  # the trail's radius
TRAIL_STEP = 0.02  # the trail's length between samples
VIEW_FROM = np.array([0.6, -1.0, 0.6])  # the view from the scene's centre, frame U (+z up): front, side, above
FIELD_OF_VIEW = np.radians(75.0)  # Meshcat's default camera, vertical


def _rectangle(x0, y0, x1, y1, depth):
    return np.array([[x0, y0, depth], [x1, y0, depth], [x1, y1, depth], [x0, y1, depth], [x0, y0, depth]]).T


def _welded_base(scenario: Scenario) -> np.ndarray | None:
    """p_WB [m] of the body an arm's directives weld to the world, or None (no arm)."""
    welds = [d.add_weld for d in scenario.robot.directives if d.add_weld] if scenario.robot is not None else []
    for weld in welds:
        if weld.parent == "world":
            return weld.X_PC.GetDeterministicValue().translation() if weld.X_PC is not None else np.zeros(3)
    return None


class ServoView(LeafSystem):
    """Draws the camera and its image in Meshcat every `period` seconds.

    Inputs ``X_WC`` (RigidTransform) and ``measurement`` (measurement_size: 3n +
    camera.STAMP, the frame as the controller receives it, the last one that arrived
    staying drawn; or 3n detections, a frame at every tick). The image plane is drawn
    `image_depth` metres ahead of the camera. The target points are drawn as spheres,
    or with draw_target False (the scene draws its own markers) as translucent halos
    around them.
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
        self._radius = self._frame_view(scenario)
        self._trail_end = None  # p_WC [m] where the trail's last piece ends
        self._trail_pieces = 0
        self._draw_static(scenario, draw_target)

    def _plane(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) as points (n, 3) on the drawn image plane, camera frame [m]."""
        return self._depth * np.column_stack((normalize(pixels, self._K_inv), np.ones(len(pixels))))

    def _corners(self, scenario: Scenario) -> np.ndarray:
        """The image's corners (4, 3) on the drawn image plane, camera frame [m]."""
        bands = image_bands(scenario)
        return self._plane(np.array([[0, 0], [bands.width, 0], [bands.width, bands.height], [0, bands.height]], float))

    def _frame_view(self, scenario: Scenario) -> float:
        """Hides Meshcat's grid, axes and backdrop and points its camera at the target and
        both camera poses (their frusta), seen from VIEW_FROM, as near as they fit in the
        view of a 4:3 window (mirrored to look from the side away from an arm's base);
        returns the radius [m] of the sphere around them."""
        for path in HIDDEN:
            self._meshcat.SetProperty(path, "visible", False)
        X_WC0 = initial_pose(scenario)
        corners = self._corners(scenario)
        p_W = np.vstack(
            (target_points(scenario), corners, X_WC0.multiply(corners.T).T, np.zeros(3), X_WC0.translation())
        )
        centre = 0.5 * (p_W.min(axis=0) + p_W.max(axis=0))
        X_UW = upright(scenario.robot.gravity if scenario.robot is not None else DEFAULT_GRAVITY)
        # The view's axes in U: back (towards the camera), right and up; each point's offsets along them.
        # From the side away from an arm's base, so that the arm is behind what it carries.
        back = VIEW_FROM / np.linalg.norm(VIEW_FROM)
        base = _welded_base(scenario)
        if base is not None and (X_UW.multiply(base - centre)[1] < 0) == (back[1] < 0):
            back[1] = -back[1]
        right = np.cross(-back, (0.0, 0.0, 1.0))
        right /= np.linalg.norm(right)
        offsets = (p_W - centre) @ X_UW.rotation().matrix().T @ np.column_stack((back, right, np.cross(right, -back)))
        half = np.tan(0.5 * FIELD_OF_VIEW)  # the view's half height at unit distance; its half width 4/3 of it
        fits = offsets[:, 0] + np.maximum(np.abs(offsets[:, 2]) / half, np.abs(offsets[:, 1]) / (4.0 / 3.0 * half))
        target = X_UW.multiply(centre)
        self._meshcat.SetCameraPose(target + 1.1 * fits.max() * back, target)
        return max(float(np.linalg.norm(p_W - centre, axis=1).max()), 1e-3)

    def _draw_static(self, scenario: Scenario, draw_target: bool) -> None:
        m, bands = self._meshcat, image_bands(scenario)
        d, width, height = self._depth, bands.width, bands.height
        corners = self._corners(scenario)
        m.SetLineSegments(f"{CAMERA}/frustum", np.zeros((3, 4)), corners.T, 2.0, FRUSTUM_COLOR)
        for name, inset, color in (
            ("border", 0.0, FRUSTUM_COLOR),
            ("outer_band", bands.outer, BAND_COLOR),
            ("inner_band", bands.a0_edge, BAND_COLOR),
        ):
            (x0, y0, _), (x1, y1, _) = self._plane(np.array([[inset, inset], [width - inset, height - inset]]))
            m.SetLine(f"{CAMERA}/image/{name}", _rectangle(x0, y0, x1, y1, d), 2.0, color)
        # The two poses, which stay: the desired one (W itself) and the initial one.
        (x0, y0, _), (x1, y1, _) = corners[0], corners[2]
        for name, X_WC, color in (
            ("desired", RigidTransform(), DESIRED_COLOR),
            ("initial", initial_pose(scenario), INITIAL_COLOR),
        ):
            m.SetLineSegments(f"{ROOT}/{name}_pose/frustum", np.zeros((3, 4)), corners.T, 2.0, color)
            m.SetLine(f"{ROOT}/{name}_pose/border", _rectangle(x0, y0, x1, y1, d), 2.0, color)
            m.SetTransform(f"{ROOT}/{name}_pose", X_WC)
        radius = 0.02 * d
        for i, p in enumerate(self._plane(desired_view(scenario))):
            m.SetObject(f"{CAMERA}/image/desired/{i}", Sphere(radius), DESIRED_COLOR)
            m.SetTransform(f"{CAMERA}/image/desired/{i}", RigidTransform(p))
            m.SetObject(f"{CAMERA}/image/measured/{i}", Sphere(1.3 * radius), MEASURED_COLOR)
        for i, p in enumerate(target_points(scenario)):
            m.SetObject(
                f"{ROOT}/target/{i}", Sphere(TARGET_SIZE * self._radius), TARGET_COLOR if draw_target else HALO_COLOR
            )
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
        p_WC = np.array(X_WC.translation())  # a copy: the input's value is updated in place
        if self._trail_end is None:
            self._trail_end = p_WC
        elif np.linalg.norm(p_WC - self._trail_end) >= TRAIL_STEP * self._radius:
            self._trail_piece(self._trail_end, p_WC, t)
            self._trail_end = p_WC

    def _trail_piece(self, start: np.ndarray, end: np.ndarray, t: float) -> None:
        """A piece of the camera-centre trail from start to end [m, W], shown from time t [s]
        on (hidden before it in a recording)."""
        path = f"{ROOT}/trail/{self._trail_pieces}"
        self._trail_pieces += 1
        self._meshcat.SetObject(path, Cylinder(TRAIL_SIZE * self._radius, np.linalg.norm(end - start)), TRAIL_COLOR)
        self._meshcat.SetTransform(
            path, RigidTransform(RotationMatrix.MakeFromOneVector(end - start, 2), 0.5 * (start + end))
        )
        self._meshcat.SetProperty(path, "visible", False, 0.0)
        self._meshcat.SetProperty(path, "visible", True, t)
