"""What the servo is built from: a scenario's ServoSpec."""

import dataclasses
import difflib

import numpy as np

from drake_vs.core.barrier import Barrier, depth_interval
from drake_vs.core.camera import normalize, project
from drake_vs.core.law import FILTER_PREFIX, KNOWN
from drake_vs.core.laws import NAMES, Law, find_law
from drake_vs.core.servo import ServoCore, ServoSpec, noise_image_error
from drake_vs.core.switching import Gains
from drake_vs.scenario.own_law import law_from_file
from drake_vs.scenario.quantities import (
    assumed_latency,
    assumed_pixel_noise,
    cbf_config,
    desired_view,
    frame_timeout_ticks,
    image_bands,
    initial_pose,
    intrinsics_estimate,
    target_points,
    terminal_error,
    true_intrinsics,
)
from drake_vs.scenario.schema import CbfConfig, Scenario


def scenario_law(s: Scenario) -> Law:
    """The law that controller.law names, a law of one's own loaded from
    controller.law_file first; raises ValueError naming the problem."""
    c = s.controller
    if c.law_file is not None:
        try:
            law_from_file(c.law_file)
        except ValueError as e:
            raise ValueError(f"controller.law_file: {e}") from None
    elif c.law_parameters:
        raise ValueError("controller.law_parameters are a law of one's own's (controller.law_file)")
    law = find_law(c.law)
    if law is None:
        own = " (or the law of controller.law_file)" if c.law_file else ""
        said = f"controller.law must be one of {', '.join(NAMES)}{own}, or cbf_NAME; got {c.law!r}"
        raise ValueError(said + nearest_law(c.law))
    return law


def nearest_law(name: str) -> str:
    """' (did you mean NAME?)' for the known law (or cbf_NAME) nearest to name, else ''."""
    known = [*KNOWN, *(FILTER_PREFIX + other for other, law in KNOWN.items() if law.filters is None)]
    nearest = difflib.get_close_matches(name, known, n=1)
    return f" (did you mean {nearest[0]}?)" if nearest else ""


def with_terminal_error(s: Scenario) -> Scenario:
    """The scenario with controller.terminal_error a number (`auto` resolved), as the laws
    take it."""
    return dataclasses.replace(s, controller=dataclasses.replace(s.controller, terminal_error=terminal_error(s)))


def servo_spec(s: Scenario) -> ServoSpec:
    """The servo core's spec: K_hat inverted and the desired points normalised once."""
    c = s.controller
    g = c.gains
    law = scenario_law(s)
    K_hat = intrinsics_estimate(s)
    K_hat_inv = np.linalg.inv(K_hat)
    squared = c.image_error == "mean_squared_norm"
    noise = assumed_pixel_noise(s)
    depths_desired = target_points(s)[:, 2].copy()
    return ServoSpec(
        law=c.law,
        period=c.period,
        bands=image_bands(s),
        K_hat=K_hat,
        K_hat_inv=K_hat_inv,
        m_desired=normalize(desired_view(s), K_hat_inv),
        depths_desired=depths_desired,
        gains=Gains(g.rotation, g.translation, g.backward, g.image),
        stop_threshold=max(c.stop_error, 2.0 * noise_image_error(K_hat_inv, noise, squared)),
        squared_error=squared,
        pixel_noise=noise,
        params=law.params_of(with_terminal_error(s)),
        barrier=barrier(cbf_config(s), depths_desired) if law.filters else None,
        latency=round(assumed_latency(s) / c.period),
        frame_timeout=frame_timeout_ticks(s),
        max_acceleration=tuple(map(float, c.max_acceleration)) if c.max_acceleration is not None else None,
        max_twist=tuple(map(float, c.max_twist)) if c.max_twist is not None else None,
        fastest=c.speed == "fastest",
        guard=c.guard,
    )


def barrier(cbf: CbfConfig, depths_desired: np.ndarray) -> Barrier:
    """The safety filter's constants from controller.cbf and the desired depths Z* [m]:
    the depth interval widened from Z* by the ratio, v weighed at the mean desired depth."""
    depth_min, depth_max = depth_interval(depths_desired, cbf.depth_ratio)
    return Barrier(cbf.margin, cbf.alpha, depth_min, depth_max, float(np.mean(depths_desired)))


def latency_ticks(s: Scenario) -> int:
    """The latency assumption 1 must cover [control periods]: the camera's, or the one
    the controller assumes, whichever is longer."""
    c = s.controller
    return max(round(s.camera.latency / c.period), round(assumed_latency(s) / c.period))


def compile_servo(s: Scenario) -> None:
    """Steps the scenario's servo core once on the view from its start, which compiles the
    kernels its ticks call (numba, cached after a first run) outside the simulation,
    where an interrupted compile is harmless."""
    pixels, _ = project(target_points(s), initial_pose(s), true_intrinsics(s))
    ServoCore(servo_spec(s)).step(pixels, np.ones(len(pixels), bool))
