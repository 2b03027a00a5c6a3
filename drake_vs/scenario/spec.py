"""What the servo is built from: a scenario's ServoSpec, and the assumption-1 check on it."""

import dataclasses

import numpy as np

from drake_vs.core.barrier import Barrier, depth_interval
from drake_vs.core.camera import normalize, project
from drake_vs.core.laws import NAMES, Law, find_law, law_from_file
from drake_vs.core.motion import integrate_body_twist
from drake_vs.core.servo import ServoCore, ServoSpec, noise_image_error
from drake_vs.core.switching import Gains, Mode, pose_twist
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
        raise ValueError(f"controller.law must be one of {', '.join(NAMES)}{own}, or cbf_NAME; got {c.law!r}")
    return law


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


def first_tick_shift(s: Scenario) -> float:
    """Largest image shift [px] of any point over the latency and the first control
    period (latency_ticks + 1 periods), for the twist of each law the controller could
    pick at the start (true depths): with a frame that old, a command acts that long
    after the image it was decided on. (With controller.max_acceleration, Table I sees
    the points where a blend to rest will have carried them: the blend needs no more.)"""
    spec = servo_spec(s)
    span = (latency_ticks(s) + 1) * spec.period
    p_WP, X_WC, K = target_points(s), initial_pose(s), true_intrinsics(s)
    pixels, _ = project(p_WP, X_WC, K)
    visible = np.ones(len(p_WP), bool)
    _, twist, est = ServoCore(spec).step(pixels, visible)
    twists = [twist]  # a CBF law's is filtered
    law = spec.servo_law
    if law.start_twists is not None:
        twists += law.start_twists(spec, spec.params, est)
    if spec.barrier is not None:  # the CBF laws' fallback
        pose = est.pose
        twists.append(pose_twist(Mode.S3, pose.r, pose.t_dir, pose.parallax, est.image_error, spec.gains))
    shifts = [
        np.max(np.linalg.norm(project(p_WP, integrate_body_twist(X_WC, w, span), K)[0] - pixels, axis=1))
        for w in twists
    ]
    return float(max(shifts))


def tick_motion_bound(spec: ServoSpec) -> tuple[str, float]:
    """What a point's image motion in one tick must not exceed (assumption 1), and its
    name: the outer band, or for a CBF law its margin [px]."""
    if spec.barrier is not None:
        return "controller.cbf.margin", spec.barrier.margin
    law = spec.servo_law
    if law.tick_bound is not None:
        return law.tick_bound(spec, spec.params)
    return "the outer band", spec.bands.outer


def assumption_1_warning(s: Scenario) -> str | None:
    """A warning when the gains break assumption 1 at the start, else None: a point could
    move further over the latency and a tick than tick_motion_bound allows."""
    shift = first_tick_shift(s)
    name, bound = tick_motion_bound(servo_spec(s))
    if shift > bound:
        over = f"the latency ({latency_ticks(s)} ticks) and the first tick" if latency_ticks(s) else "the first tick"
        return f"gains may break assumption 1: {over} can move a point {shift:.1f} px, more than {name} ({bound:g} px)"
    return None
