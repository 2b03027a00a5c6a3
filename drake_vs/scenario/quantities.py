"""What a scenario's plain data means in the types the systems use: the target's points,
the intrinsics, the start pose, the image bands, the desired view, and the settings that
default to others (the assumed noise and latency, the frame timeout, the terminal phase,
the CBF filter, the rendered camera). The schema (scenario.schema) holds the data alone."""

import copy

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraConfig as DrakeCameraConfig

from drake_vs.core.camera import project
from drake_vs.core.detection import DETECTOR_PIXEL_NOISE
from drake_vs.core.rotation import rotation_from_exponential
from drake_vs.core.switching import ImageBands
from drake_vs.scenario.schema import (
    AUTO_TERMINAL_ERROR,
    DEFAULT_FRAME_TIMEOUT_TICKS,
    CbfConfig,
    HandEyeErrorConfig,
    Scenario,
)


def target_points(s: Scenario) -> np.ndarray:
    """Target points p_WP (n, 3) [m]."""
    return np.asarray(s.target.points, dtype=float).reshape(-1, 3)


def true_intrinsics(s: Scenario) -> np.ndarray:
    """The camera's true K (3, 3) [px]."""
    return np.asarray(s.camera.K, dtype=float)


def intrinsics_estimate(s: Scenario) -> np.ndarray:
    """K_hat (3, 3) [px], the intrinsics the controller believes: camera.K_estimate, or K."""
    return true_intrinsics(s) if s.camera.K_estimate is None else np.asarray(s.camera.K_estimate, dtype=float)


def initial_pose(s: Scenario) -> RigidTransform:
    """The start X_WC."""
    return RigidTransform(rotation_from_exponential(s.initial_camera.rotation), s.initial_camera.position)


def image_bands(s: Scenario) -> ImageBands:
    """The image and its bands A2 (outer) and A1 (inner) [px]."""
    c = s.controller
    return ImageBands(s.camera.width, s.camera.height, c.inner_band, c.outer_band)


def cbf_config(s: Scenario) -> CbfConfig:
    """controller.cbf, or its defaults."""
    return s.controller.cbf or CbfConfig()


def desired_view(s: Scenario) -> np.ndarray:
    """The desired view (n, 2) [px], taken by the true camera at X_WC = identity."""
    return project(target_points(s), RigidTransform(), true_intrinsics(s))[0]


def assumed_pixel_noise(s: Scenario) -> float:
    """The measurement noise [px] the estimator assumes: controller.pixel_noise, by
    default the camera's (for a rendered camera, the detector's measured noise)."""
    c = s.controller
    if c.pixel_noise is not None:
        return c.pixel_noise
    return DETECTOR_PIXEL_NOISE if s.camera.measurement == "rendered" else s.camera.pixel_noise


def assumed_latency(s: Scenario) -> float:
    """The latency [s] the controller compensates: controller.latency, by default the camera's."""
    c = s.controller
    return s.camera.latency if c.latency is None else c.latency


def frame_timeout_ticks(s: Scenario) -> int:
    """controller.frame_timeout in control periods (default DEFAULT_FRAME_TIMEOUT_TICKS)."""
    c = s.controller
    return DEFAULT_FRAME_TIMEOUT_TICKS if c.frame_timeout is None else round(c.frame_timeout / c.period)


def terminal_error(s: Scenario) -> float:
    """controller.terminal_error, `auto` resolved: AUTO_TERMINAL_ERROR with a noisy
    camera (assumed noise above zero), 0 (never) with exact data."""
    c = s.controller
    if c.terminal_error == "auto":
        return AUTO_TERMINAL_ERROR if assumed_pixel_noise(s) > 0 else 0.0
    return float(c.terminal_error)


def render_config(s: Scenario) -> DrakeCameraConfig:
    """camera.render (or Drake's defaults) with the image size and intrinsics of the
    camera: width, height and K."""
    config = copy.copy(s.camera.render or DrakeCameraConfig())
    K = true_intrinsics(s)
    config.width, config.height = s.camera.width, s.camera.height
    config.focal = DrakeCameraConfig.FocalLength(x=K[0, 0], y=K[1, 1])
    config.center_x, config.center_y = K[0, 2], K[1, 2]
    return config


def hand_eye_transform(error: HandEyeErrorConfig) -> RigidTransform:
    """X_CT: the camera's true frame T in the model's camera frame C."""
    return RigidTransform(rotation_from_exponential(error.rotation), np.asarray(error.translation, dtype=float))
