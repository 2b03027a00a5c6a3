"""Benchmarks: python -m drake_vs.bench [--json] [--repeats N].

Reports the median cost of one control tick's math (pose estimation and the switching
law, replayed on the noisy frames of a closed loop) for several point counts, and with
the CBF law's QP solved at every tick; the realtime factor of the free-flying
diagram on Example 2 and of the arm diagrams on the arm examples (6 and 7 joints, and
the UR-like arm),
beside the same core stepped in a plain loop on Example 2; the sweep throughput in
trials per minute; and, for the rendered camera, its realtime factor and the marker
detector's error against the exact projection. Medians over repeats, because this is
meant for noisy machines.
"""

import argparse
import copy
import dataclasses
import functools
import json
import statistics
import sys
import timeit

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from drake_vs.carriers import build_carrier
from drake_vs.core.barrier import barrier_rows, shortfall
from drake_vs.core.camera import normalize, project, project_matrix34, split_measurement
from drake_vs.core.laws import LAWS, find_law
from drake_vs.core.motion import integrate_body_twist
from drake_vs.core.rotation import rotation_from_exponential
from drake_vs.core.servo import Command, ServoCore
from drake_vs.core.switching import Mode
from drake_vs.diagram import add_camera, simulate
from drake_vs.scenario import load_scenario, servo_spec
from drake_vs.scenario.quantities import (
    cbf_config,
    image_bands,
    initial_pose,
    intrinsics_estimate,
    target_points,
    true_intrinsics,
)
from drake_vs.scenario.shipped import shipped_files
from drake_vs.scenario.spec import barrier

DIAGRAMS = shipped_files()
EXAMPLE2 = DIAGRAMS / "example2.yaml"
REALTIME_SCENARIOS = (
    "example2.yaml",
    "example2_cbf.yaml",
    "arm_example1.yaml",
    "arm_example2.yaml",
    "arm7_example2.yaml",
    "ur_example2.yaml",
)
RENDERED_SCENARIOS = ("example2_rendered.yaml",)
POINT_COUNTS = (8, 32, 128, 512)


REPLAY_TICKS = 200  # 10 s of Example 2's period: the large first motions and the approach


def tick_case(n: int, seed: int = 0):
    """A tick's inputs for n points: the servo spec (0.25 px of assumed pixel noise), the
    points p_WP (m), the true K, a start X_WC from which every point is inside the image,
    and REPLAY_TICKS draws of 0.25 px pixel noise."""
    scenario = load_scenario(EXAMPLE2)
    K = true_intrinsics(scenario)
    rng = np.random.default_rng(seed)
    X_WC = RigidTransform(rotation_from_exponential([0.1, -0.25, 0.05]), [0.08, -0.04, -0.1])
    p_WP = rng.uniform([-0.2, -0.15, 0.65], [0.2, 0.15, 0.95], (n, 3))
    desired = project(p_WP, RigidTransform(), K)[0]
    spec = dataclasses.replace(
        servo_spec(scenario),
        m_desired=normalize(desired, np.linalg.inv(intrinsics_estimate(scenario))),
        depths_desired=p_WP[:, 2].copy(),
        pixel_noise=0.25,
    )
    return spec, p_WP, K, X_WC, rng.normal(scale=0.25, size=(REPLAY_TICKS, n, 2))


def closed_loop(spec, p_WP: np.ndarray, K: np.ndarray, X_WC: RigidTransform, noise: np.ndarray):
    """(frames, modes): the noisy frames (pixels, visible) a servo core sees when its twists
    move the free-flying camera from X_WC, one per noise draw, and its modes. Replayed,
    each tick's frame agrees with what the core predicts from its twists, as in a run."""
    core, frames, modes = ServoCore(spec), [], []
    for draw in noise:
        pixels, depths = project(p_WP, X_WC, K)
        frames.append((pixels + draw, depths > 0))
        mode, twist, _ = core.step(*frames[-1])
        modes.append(mode)
        X_WC = integrate_body_twist(X_WC, twist, spec.period)
    return frames, modes


def replay_microseconds(spec, frames: list, repeats: int) -> float:
    """Median over repeats of the time per tick [µs] of a new servo core stepped on the
    frames: estimation and control law, as the Diagram's two systems call them."""

    def replay():
        core = ServoCore(spec)
        for frame in frames:
            core.advance(*frame)

    replay()
    return 1e6 * statistics.median(timeit.repeat(replay, number=1, repeat=repeats)) / len(frames)


def tick_microseconds(n: int, repeats: int) -> float:
    spec, p_WP, K, X_WC, noise = tick_case(n)
    return replay_microseconds(spec, closed_loop(spec, p_WP, K, X_WC, noise)[0], repeats)


def cbf_tick(n: int, repeats: int) -> dict:
    """tick_microseconds for the cbf law, with the safety filter's margin 10 px beyond the
    point nearest the border at the start, so that the first nominal twists break a row:
    {"us": the median tick [µs], "filtered": the share of ticks at which the filter
    changed the twist (its QP solved), "qp_us": the median [µs] of one solve of its QP, on
    the first frame's rows and the switching law's twist there, which breaks them}."""
    spec, p_WP, K, X_WC, noise = tick_case(n)
    nearest = float(spec.bands.distances(project(p_WP, X_WC, K)[0]).min())
    cbf = dataclasses.replace(cbf_config(load_scenario(DIAGRAMS / "example2_cbf.yaml")), margin=nearest + 10.0)
    filtered_spec = dataclasses.replace(spec, law="cbf", barrier=barrier(cbf, spec.depths_desired))
    frames, modes = closed_loop(filtered_spec, p_WP, K, X_WC, noise)
    pixels, visible = frames[0]
    _, nominal, _ = ServoCore(spec).step(pixels, visible)
    detections = np.concatenate((np.ravel(pixels), visible))
    A, lower = barrier_rows(
        detections, spec.K_hat, spec.K_hat_inv, spec.bands.width, spec.bands.height, filtered_spec.barrier
    )
    if not shortfall(A, lower, nominal) > 0.0:
        raise RuntimeError("the cbf benchmark's nominal twist meets every row: its QP would not be solved")
    solve = functools.partial(filtered_spec._safety_filter.solve, nominal, A, lower)
    qp = 1e6 * statistics.median(timeit.repeat(solve, number=20, repeat=repeats)) / 20
    return {
        "us": replay_microseconds(filtered_spec, frames, repeats),
        "filtered": modes.count(Mode.FILTERED) / len(modes),
        "qp_us": qp,
    }


def law_tick(n: int, law: str, repeats: int, config=None) -> float:
    """tick_microseconds for another law (its `config`: its section's dataclass, default
    its defaults), on the frames of its own closed loop from the same start."""
    spec, p_WP, K, X_WC, noise = tick_case(n)
    chosen = find_law(law)
    section = config if config is not None else (chosen.config() if chosen.config else None)
    params = section if chosen.params is None else chosen.params(None, section)
    law_spec = dataclasses.replace(spec, law=law, params=params)
    return replay_microseconds(law_spec, closed_loop(law_spec, p_WP, K, X_WC, noise)[0], repeats)


def law_ticks(repeats: int) -> dict:
    """Every other registered law's tick at n = 8 [µs], at its defaults."""
    others = [name for name, law in LAWS.items() if name != "switching" and law.filters is None]
    return {name: law_tick(8, name, repeats) for name in others}


def realtime_factor(name: str, repeats: int) -> float:
    """Median simulated time over wall time for a shipped scenario."""
    scenario = load_scenario(DIAGRAMS / name)
    factors = []
    for _ in range(repeats):
        trajectory = simulate(scenario)
        factors.append(scenario.simulation.duration / trajectory.wall_time)
    return statistics.median(factors)


def plain_loop_factor(name: str, repeats: int) -> float:
    """Median simulated time over wall time of the same servo core stepped in a plain loop,
    without the Simulator: the true projection, one core step and the exact motion of the
    free-flying camera per tick. The floor that the Diagram's figure is measured against."""
    scenario = load_scenario(DIAGRAMS / name)
    spec, p_WP, K = servo_spec(scenario), target_points(scenario), true_intrinsics(scenario)
    ticks = spec.ticks(scenario.simulation.duration)
    factors = []
    for _ in range(repeats):
        core, X_WC = ServoCore(spec), initial_pose(scenario)
        start = timeit.default_timer()
        for _ in range(ticks):
            pixels, depths = project(p_WP, X_WC, K)
            core.advance(pixels, depths > 0)
            X_WC = integrate_body_twist(X_WC, Command.split(core.command)[1], spec.period)
        factors.append(scenario.simulation.duration / (timeit.default_timer() - start))
    return statistics.median(factors)


def sweep_trials_per_minute(trials: int, workers: int = 2) -> float:
    """Trials of diagrams/sweep_global.yaml (switching law) finished per minute by a pool
    of worker processes, once the workers have started."""
    from concurrent.futures import ProcessPoolExecutor

    from pydrake.common.yaml import yaml_dump_typed

    from drake_vs.sweep import Trial, load_sweep, run_trial_of_text

    sweep, bases = load_sweep(DIAGRAMS / "sweep_global.yaml")
    base = bases[""]
    text = yaml_dump_typed(base)  # as run_sweep sends it
    with ProcessPoolExecutor(workers) as executor:
        first = [Trial(0, "switching", 0, 0, 0)] * workers
        list(executor.map(run_trial_of_text, [text] * workers, [sweep] * workers, first))
        start = timeit.default_timer()
        batch = [Trial(k, "switching", 0.0, 0.0, 0) for k in range(trials)]
        list(executor.map(run_trial_of_text, [text] * trials, [sweep] * trials, batch))
        return 60.0 * trials / (timeit.default_timer() - start)


def detector_accuracy(name: str = "example2.yaml", every: int = 10) -> dict:
    """The rendered camera's marker detector against the exact projection, on the same
    poses: every `every`-th camera pose of the analytic run of a shipped scenario,
    rendered. Returns the bias and standard deviation [px] of detected minus exact
    pixels (u and v), over the points whose marker lies wholly inside the image (at
    least its image radius and 1 px from the border); the detection rate of those
    points; and the median wall time of a frame (render and detection) [ms]."""
    scenario = load_scenario(DIAGRAMS / name)
    run = simulate(scenario)
    rendered = copy.deepcopy(scenario)
    rendered.camera.measurement = "rendered"
    builder = DiagramBuilder()
    carrier = build_carrier(rendered, period=rendered.controller.period)
    body = builder.AddSystem(carrier.diagram)
    measurement, _, _ = add_camera(builder, rendered, carrier, body, rendered.controller.period)
    builder.ExportOutput(measurement, "measurement")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    body.GetInputPort("twist").FixValue(body.GetMyContextFromRoot(context), np.zeros(6))
    camera = carrier.diagram.GetSubsystemByName("camera")
    camera_context = camera.GetMyContextFromRoot(context)
    K, p_WP, bands = true_intrinsics(scenario), target_points(scenario), image_bands(scenario)
    errors, inside_seen, times = [], [], []
    for R_WC, p_WC in zip(run.camera_rotation[::every], run.camera_position[::every], strict=True):
        X_WC = np.hstack((R_WC, p_WC[:, None]))
        camera_context.SetDiscreteState(np.concatenate(([0.0], X_WC.ravel())))
        start = timeit.default_timer()
        pixels, seen = split_measurement(diagram.GetOutputPort("measurement").Eval(context))
        times.append(timeit.default_timer() - start)
        exact, depths = project_matrix34(p_WP, X_WC, K)
        radius = K[0, 0] * rendered.camera.marker_radius / depths
        inside = (depths > 0) & (bands.distances(exact) >= radius + 1.0)
        errors.append((pixels - exact)[inside & seen])
        inside_seen += list(seen[inside])
    errors = np.vstack(errors)
    return {
        "bias_px": errors.mean(axis=0).tolist(),
        "std_px": errors.std(axis=0).tolist(),
        "detection_rate": float(np.mean(inside_seen)),
        "frame_ms": 1e3 * statistics.median(times),
        "frames": len(times),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m drake_vs.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--repeats", type=int, default=7, help="repeats for each median (default 7)")
    parser.add_argument("--only", nargs="+", metavar="MEASURE", help="measure only these (the --json keys)")
    args = parser.parse_args(argv)
    slow = max(3, args.repeats // 2)
    measures = {
        "tick_us": lambda: {str(n): tick_microseconds(n, args.repeats) for n in POINT_COUNTS},
        "cbf_tick": lambda: {"8": cbf_tick(8, args.repeats)},
        "law_tick_us": lambda: law_ticks(args.repeats),
        "realtime_factor": lambda: {name: realtime_factor(name, slow) for name in REALTIME_SCENARIOS},
        "plain_loop_realtime_factor": lambda: {"example2.yaml": plain_loop_factor("example2.yaml", slow)},
        "sweep_trials_per_minute": lambda: sweep_trials_per_minute(trials=8 * args.repeats),
        # One run each: a rendered run takes tens of seconds, nearly all of it rendering.
        "rendered_realtime_factor": lambda: {name: realtime_factor(name, 1) for name in RENDERED_SCENARIOS},
        "detector": detector_accuracy,
    }
    unknown = set(args.only or ()) - set(measures)
    if unknown:
        parser.error(f"--only takes {', '.join(measures)}; got {', '.join(sorted(unknown))}")
    results = {name: measure() for name, measure in measures.items() if not args.only or name in args.only}
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    _print(results)
    return 0


def _print(results: dict) -> None:
    if "tick_us" in results:
        print("control tick (estimation + switching law, on a closed loop's frames), median µs:")
        for n, us in results["tick_us"].items():
            print(f"  n = {n:>3}: {us:8.1f} µs")
    for n, tick in results.get("cbf_tick", {}).items():
        share = 100 * tick["filtered"]
        print(f"  cbf law, n = {n:>3}: {tick['us']:8.1f} µs (its QP solved at {share:.1f} % of the ticks)")
        print(f"  one solve of its QP, n = {n:>3}: {tick['qp_us']:8.1f} µs")
    for law, us in results.get("law_tick_us", {}).items():
        print(f"  {law} law, n =   8: {us:8.1f} µs")
    if "realtime_factor" in results:
        print("diagram simulated faster than real time, median:")
        for name, factor in results["realtime_factor"].items():
            print(f"  {name}: {factor:.0f}x")
    if "plain_loop_realtime_factor" in results:
        print("the same servo core in a plain loop (no Simulator), median:")
        for name, factor in results["plain_loop_realtime_factor"].items():
            print(f"  {name}: {factor:.0f}x")
    if "sweep_trials_per_minute" in results:
        print(
            f"sweep throughput (sweep_global.yaml, 2 workers): {results['sweep_trials_per_minute']:.0f} trials/minute"
        )
    if "rendered_realtime_factor" in results:
        print("rendered camera, one run:")
        for name, factor in results["rendered_realtime_factor"].items():
            print(f"  {name}: {factor:.1f}x")
    if "detector" in results:
        d = results["detector"]
        print(
            f"marker detector against the exact projection ({d['frames']} frames of example2.yaml): bias "
            f"{d['bias_px'][0]:+.3f} / {d['bias_px'][1]:+.3f} px, std {d['std_px'][0]:.3f} / {d['std_px'][1]:.3f} px "
            f"(u / v), detection rate {100 * d['detection_rate']:.1f} %, {d['frame_ms']:.1f} ms a frame"
        )


if __name__ == "__main__":
    sys.exit(main())
