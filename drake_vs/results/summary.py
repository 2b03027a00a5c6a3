"""The figures of a run's summary.json, measured on the true poses and projections."""

import numpy as np

from drake_vs.core.estimation import EstimateStatus
from drake_vs.core.rotation import rotation_angles
from drake_vs.core.servo import CONSISTENT, INCONSISTENT
from drake_vs.core.speed import GUARD, LIMITS
from drake_vs.core.switching import Mode
from drake_vs.results.trajectory import STOP_REASONS, CarrierStatus, Trajectory
from drake_vs.scenario.quantities import desired_view, target_points
from drake_vs.scenario.schema import Scenario
from drake_vs.scenario.spec import latency_ticks, servo_spec


def _converged_since(state: np.ndarray, time: np.ndarray, settle_time: float):
    """Index of the first tick of the converged stretch that ends the trajectory, if it
    lasts at least settle_time [s], else None."""
    if len(state) == 0 or state[-1] != Mode.CONVERGED:
        return None
    not_converged = np.nonzero(state != Mode.CONVERGED)[0]
    since = 0 if len(not_converged) == 0 else int(not_converged[-1]) + 1
    return since if time[-1] - time[since] >= settle_time - 1e-9 else None


def count_switches(state: np.ndarray) -> int:
    """Changes of the commanded law along a mode sequence. CONVERGED only marks that the
    law regulating at the goal has its error below the stop threshold: entering or
    leaving it changes no law and is not counted."""
    # CONVERGED carries the law of the last tick before it that was not CONVERGED.
    last = np.where(state == Mode.CONVERGED, 0, np.arange(len(state)))
    law = state[np.maximum.accumulate(last)] if len(state) else state
    return int(np.count_nonzero(np.diff(law)))


def summarize(trajectory: Trajectory, scenario: Scenario) -> dict:
    """The figures of summary.json (docs/simulating.md): convergence, field of view, path, all
    from the true poses and projections, beside what the controller measured."""
    tr, s, spec = trajectory, scenario, servo_spec(scenario)
    margins = spec.bands.distances(tr.image_points.reshape(-1, 2))
    margins = np.where(tr.depth.ravel() > 0, margins, -np.inf).reshape(tr.depth.shape)
    steps = np.linalg.norm(np.diff(tr.camera_position, axis=0), axis=1)
    shifts = np.linalg.norm(np.diff(tr.image_points, axis=0), axis=2)
    span = latency_ticks(s) + 1  # a command acts this many ticks after its image was exposed
    spans = np.linalg.norm(tr.image_points[span:] - tr.image_points[:-span], axis=2) if len(tr.time) > span else shifts
    since = _converged_since(tr.state, tr.time, s.controller.settle_time)
    centroid = target_points(s).mean(axis=0)
    max_shift = float(shifts.max()) if shifts.size else 0.0
    duration = float(tr.time[-1] + spec.period) if len(tr.time) else 0.0
    last_second = tr.time >= duration - 1.0
    pixel_error = np.linalg.norm(tr.image_points - desired_view(s), axis=2).mean(axis=1)
    switches = count_switches(tr.state)
    speeds = {name: _largest_norm(twist) for name, twist in (("rotation", tr.omega), ("translation", tr.v))}
    return {
        "law": s.controller.law,
        "converged": since is not None,
        "time_to_converge": float(tr.time[since]) if since is not None else None,
        "time_to_5_percent": time_to_fraction(tr.time, pixel_error, 0.05),
        "stop_threshold": spec.stop_threshold,
        "fov_kept": bool(np.all(margins >= 0)),
        "min_margin_px": float(margins.min()),
        "max_tick_shift_px": max_shift,
        "image_path_px": float(shifts.sum(axis=0).mean()) if shifts.size else 0.0,
        "max_latency_shift_px": float(spans.max()) if spans.size else 0.0,
        "assumption_1_held": bool((spans.max() if spans.size else 0.0) <= spec.tick_bound[1]),
        "ticks": {mode.name: int(np.count_nonzero(tr.state == mode)) for mode in Mode},
        "end_mode": Mode(int(tr.state[-1])).name if len(tr.state) else "",
        **speed_figures(tr),
        "switches": switches,
        "switches_per_second": switches / duration if duration > 0 else 0.0,
        "estimates": {status.name: int(np.count_nonzero(tr.estimate_status == status)) for status in EstimateStatus},
        "path_length": float(steps.sum()),
        "straight_line_length": float(np.linalg.norm(tr.camera_position[0])),
        "max_distance_to_target": float(np.linalg.norm(tr.camera_position - centroid, axis=1).max()),
        "final_position_error": float(np.linalg.norm(tr.camera_position[-1])),
        "final_rotation_error": float(rotation_angles(tr.camera_rotation[-1])),
        "settled_image_error_px": float(pixel_error[last_second].mean()),
        **camera_chain_figures(tr, s, spec.period),
        "peak_rotation_speed": speeds["rotation"],
        "peak_translation_speed": speeds["translation"],
        **command_figures(tr, spec.period),
        "simulated_time": duration,
        "robot_status": CarrierStatus(tr.arm.robot_status).name.lower() if tr.arm else None,
        "stop_reason": STOP_REASONS.get(CarrierStatus(tr.arm.robot_status)) if tr.arm else None,
        **arm_figures(tr, spec.period),
        "wall_time": tr.wall_time,
        "realtime_factor": duration / tr.wall_time if tr.wall_time > 0 else None,
        "wall_time_per_tick": tr.wall_time / len(tr.time) if len(tr.time) else 0.0,
    }


def time_to_fraction(time: np.ndarray, error: np.ndarray, fraction: float) -> float | None:
    """The first time [s] at which the error is at most `fraction` of its first value (of
    the true mean pixel error: the image's own measure of progress); None if never."""
    reached = np.flatnonzero(error <= fraction * error[0]) if len(error) else ()
    return float(time[reached[0]]) if len(reached) else None


def speed_figures(tr: Trajectory) -> dict:
    """How the core scaled the laws' twists (core.speed): the ticks each bound set the
    factor, the ticks the guard of assumption 1 did, and its least factor there (1: it
    never acted)."""
    guarded = tr.speed_limit == GUARD
    return {
        "speed_limits": {name: int(np.count_nonzero(tr.speed_limit == k)) for k, name in enumerate(LIMITS)},
        "guard_ticks": int(np.count_nonzero(guarded)),
        "least_guard_factor": float(tr.speed_factor[guarded].min()) if guarded.any() else 1.0,
    }


def command_figures(tr: Trajectory, period: float) -> dict:
    """The commanded twist's largest change per second, rotation [rad/s^2] and translation
    [m/s^2], and of that change per second (jerk) [rad/s^3, m/s^3], tick to tick."""
    figures = {}
    for name, twist in (("rotation", tr.omega), ("translation", tr.v)):
        acceleration = np.diff(twist, axis=0) / period
        jerk = np.diff(acceleration, axis=0) / period
        figures[f"peak_commanded_acceleration_{name}"] = _largest_norm(acceleration)
        figures[f"peak_commanded_jerk_{name}"] = _largest_norm(jerk)
    return figures


def arm_figures(tr: Trajectory, period: float) -> dict:
    """An arm's room at the start and at its least along the run (manipulability,
    arm_systems.manipulability; the smallest distance of a joint to its limit [rad]), and
    its peak joint speed [rad/s] and acceleration [rad/s^2], tick to tick, and its least
    room along the servo's previewed way (ArmRecord.path_room); None without an arm."""
    names = ("start_manipulability", "min_manipulability", "start_limit_distance", "min_limit_distance")
    names += ("peak_joint_speed", "peak_joint_acceleration", "path_room")
    if tr.arm is None or not len(tr.arm.q):
        return dict.fromkeys(names)
    speed = np.diff(tr.arm.q, axis=0) / period
    values = (tr.arm.manipulability[0], tr.arm.manipulability.min(), tr.arm.limit_distance[0])
    values += (tr.arm.limit_distance.min(), np.abs(speed).max(initial=0.0))
    values += (np.abs(np.diff(speed, axis=0) / period).max(initial=0.0), tr.arm.path_room)
    return {name: float(value) for name, value in zip(names, values, strict=True)}


def _largest_norm(rows: np.ndarray) -> float:
    return float(np.linalg.norm(rows, axis=1).max(initial=0.0))


def camera_chain_figures(tr: Trajectory, s: Scenario, period: float) -> dict:
    """What the camera's chain did and how the controller took it: the frames lost and
    the ticks without a new frame, the oldest frame acted on [s], the wrong matches and
    how many the estimator told inconsistent (flagged), took as consistent (accepted),
    and the points it flagged that were no wrong match (false flags). A frame's wrong
    matches are logged at its exposure, its flags at its arrival."""
    ages = tr.time - tr.frame_exposure
    used = np.isfinite(ages)
    arrived = np.flatnonzero(tr.frame_fresh & used)
    exposed = np.clip(np.round(tr.frame_exposure[arrived] / period).astype(int), 0, len(tr.time) - 1)
    wrong, status = tr.wrong_matches[exposed], tr.point_status[arrived]
    return {
        "frames_dropped": int(tr.frame_dropped.sum()),
        "ticks_without_new_frame": int(np.count_nonzero(~tr.frame_fresh)),
        "max_frame_age": float(ages[used].max()) if used.any() else None,
        "wrong_matches": int(tr.wrong_matches.sum()),
        "wrong_matches_flagged": int(np.count_nonzero(wrong & (status == INCONSISTENT))),
        "wrong_matches_accepted": int(np.count_nonzero(wrong & (status == CONSISTENT))),
        "false_flags": int(np.count_nonzero(~wrong & (status == INCONSISTENT))),
    }


def _factor(factor: float | None) -> str:
    """A realtime factor as 403x, 12.4x or 0.48x."""
    if factor is None:
        return "?x"
    return f"{factor:.0f}x" if factor >= 100 else f"{factor:.3g}x"


def format_summary(summary: dict) -> str:
    """A few human-readable lines."""
    s = summary
    converged = f"converged at {s['time_to_converge']:.2f} s" if s["converged"] else "did NOT converge"
    ticks = ", ".join(f"{name} {count}" for name, count in s["ticks"].items() if count)
    return "\n".join(
        (
            f"law {s['law']}: {converged}; every point kept in the image: {'yes' if s['fov_kept'] else 'NO'} "
            f"(closest {s['min_margin_px']:.1f} px from the border)",
            f"ticks per state: {ticks}; {s['switches']} switches",
            f"camera path {s['path_length']:.3f} m for a straight line of {s['straight_line_length']:.3f} m; "
            f"farthest {s['max_distance_to_target']:.3f} m from the target",
            f"final error {1000 * s['final_position_error']:.3f} mm, {np.degrees(s['final_rotation_error']):.4f} deg; "
            f"largest image shift per tick {s['max_tick_shift_px']:.2f} px",
            _speed_line(s),
            f"simulated {s['simulated_time']:.1f} s in {s['wall_time']:.2f} s "
            f"({_factor(s['realtime_factor'])} real time)",
        )
        + ((_robot_line(s),) if s["robot_status"] else ())
    )


def _speed_line(s: dict) -> str:
    """What set the speed of the twists: the law, the guard of assumption 1 (and its least
    factor), the budget, speed fastest's step."""
    said = {
        "law": "the law's own",
        "guard": "the guard of assumption 1",
        "budget": "the budget",
        "step": "fastest's step",
    }
    counts = [f"{said[name]} {count}" for name, count in s["speed_limits"].items() if count]
    line = f"ticks per speed set by: {', '.join(counts) or 'none'}"
    if s["guard_ticks"]:
        line += f" (the guard's least factor {s['least_guard_factor']:.2f})"
    return line


def _robot_line(s: dict) -> str:
    """The arm's status (and why it stopped), its room at the start, and whether it could
    follow the servo's previewed way."""
    status = s["robot_status"] + (f" ({s['stop_reason']})" if s["stop_reason"] else "")
    line = (
        f"robot status: {status}; start manipulability {s['start_manipulability']:.3f} (least "
        f"{s['min_manipulability']:.3f}), {s['start_limit_distance']:.2f} rad from a joint limit (least "
        f"{s['min_limit_distance']:.2f}); peak joint speed {s['peak_joint_speed']:.2f} rad/s"
    )
    if s["path_room"] == 0.0:
        line += (
            "\nthe servo's way, previewed at the start, leaves what the arm can follow from its start "
            "(its reach, its joint limits or a singularity): it will stop on the way"
        )
    return line
