import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import DIAGRAMS, K_PAPER, ROOT, joint_limit_start
from pin_runs import EXAMPLES, arithmetic_settings, check_against_pins, pin_arrays, pinned_run, tolerances
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator

from drake_vs.carriers.free_flying import FreeFlyingCamera
from drake_vs.core import barrier, prediction, servo
from drake_vs.core import switching as switching_math
from drake_vs.core.camera import normalize, project, split_measurement, stamped
from drake_vs.core.estimation import EstimateStatus
from drake_vs.core.laws import switching
from drake_vs.core.motion import integrate_body_twist
from drake_vs.core.servo import CONSISTENT, Command, Estimate, ServoCore
from drake_vs.core.switching import Mode
from drake_vs.diagram import build_diagram, simulate
from drake_vs.results.trajectory import CarrierStatus
from drake_vs.scenario import compile_servo, load_scenario, servo_spec
from drake_vs.systems.servo_systems import CameraProjection, PoseEstimator

DATA = ROOT / "tests" / "data"


@pytest.fixture
def example2():
    return load_scenario(DIAGRAMS / "example2.yaml")


def test_the_diagram_is_named_and_exports_its_ports(example2):
    diagram = build_diagram(example2).diagram
    assert diagram.get_name() == "drake_vs_free_flying_camera"
    names = {s.get_name() for s in diagram.GetSystems()}
    assert {"carrier", "projection", "pose_estimator", "controller"} <= names
    for port in ("X_WC", "twist", "mode", "carrier_status"):
        assert diagram.HasOutputPort(port)
    controller = diagram.GetSubsystemByName("controller")
    for i in range(controller.num_input_ports()):
        for j in range(controller.num_output_ports()):
            assert not controller.HasDirectFeedthrough(i, j)  # the twist is state: no algebraic loop


@pytest.mark.parametrize("name", ["example2.yaml", "example2_cbf.yaml"])
def test_each_logged_tick_is_the_servo_core_stepped_on_that_ticks_view(name):
    """The Diagram runs the servo core's tick: replaying the core over the logged views
    (exact pixels) gives every logged mode, twist and estimate of the Diagram's two
    systems, the CBF laws' filter included."""
    example2 = load_scenario(DIAGRAMS / name)
    example2.simulation.duration = 30.0
    tr = simulate(example2)
    assert len(tr.time) == 600
    np.testing.assert_allclose(np.diff(tr.time), 0.05)
    assert (name == "example2.yaml") or (tr.state == Mode.FILTERED).any()  # the filter acts
    core = ServoCore(servo_spec(example2))
    for k in range(len(tr.time)):
        mode, twist, est = core.step(tr.image_points[k], np.ones(8, bool))
        assert tr.state[k] == mode
        np.testing.assert_allclose(np.concatenate((tr.omega[k], tr.v[k])), twist, atol=1e-12)
        assert tr.estimate_status[k] == est.pose.status
        np.testing.assert_allclose(tr.r_estimate[k], est.pose.r, atol=1e-12)
        assert tr.image_error[k] == pytest.approx(est.image_error, abs=1e-15)
    # and the next pose is this one moved by the commanded twist for one period
    X_k = RigidTransform(RotationMatrix(tr.camera_rotation[57]), tr.camera_position[57])
    X_next = integrate_body_twist(X_k, np.concatenate((tr.omega[57], tr.v[57])), 0.05)
    np.testing.assert_allclose(X_next.translation(), tr.camera_position[58], atol=1e-12)


def test_a_run_compiles_no_kernel_that_compile_servo_did_not():
    """compile_servo steps the servo core once, outside the simulation, where a first
    run's compile can be interrupted; the Diagram's systems hand the kernels arrays of
    the same types (writable copies of the state's read-only values), so the run
    compiles nothing more."""
    scenario = load_scenario(DIAGRAMS / "example2_cbf.yaml")
    scenario.simulation.duration = 0.5
    compile_servo(scenario)  # drake-vs-simulate steps the core once before the run
    kernels = (servo._estimate, servo.brought_forward, switching_math.pose_twist, barrier.barrier_rows)
    kernels += (barrier.shortfall,)
    before = [len(kernel.signatures) for kernel in kernels]
    simulate(scenario)
    assert [len(kernel.signatures) for kernel in kernels] == before


def test_an_arm_run_compiles_no_kernel_once_its_diagram_is_built():
    """The arm's carrier compiles the kernels its ticks call as it is built (outside the
    simulation), and compile_servo compiles the servo's (the acceleration bound's too):
    the run compiles nothing more."""
    from drake_vs.carriers import arm_systems
    from drake_vs.core import motion
    from drake_vs.diagram import build_diagram

    scenario = load_scenario(DIAGRAMS / "arm_example2.yaml")
    scenario.simulation.duration = 0.5
    scenario.controller.max_acceleration = [0.5, 0.25]
    compile_servo(scenario)
    build_diagram(scenario)
    kernels = (servo._estimate, switching._tick, servo.brought_forward, motion.rate_limited)
    kernels += (motion.body_twist, arm_systems.follows, arm_systems.manipulability)
    before = [len(kernel.signatures) for kernel in kernels]
    simulate(scenario)
    assert [len(kernel.signatures) for kernel in kernels] == before


def test_a_cbf_run_with_the_acceleration_bound_compiles_no_kernel_once_its_diagram_is_built():
    """The CBF filter's anticipation (prediction.ahead, called from Python at every tick with
    the bound) is compiled by compile_servo, with the types of the run."""
    from drake_vs.core import motion
    from drake_vs.diagram import build_diagram

    scenario = load_scenario(DIAGRAMS / "example2_cbf.yaml")
    scenario.simulation.duration = 0.5
    scenario.controller.max_acceleration = [0.5, 0.25]
    compile_servo(scenario)
    build_diagram(scenario)
    kernels = (servo.brought_forward, prediction.ahead, switching_math.pose_twist, motion.rate_limited)
    kernels += (barrier.barrier_rows, barrier.shortfall)
    before = [len(kernel.signatures) for kernel in kernels]
    simulate(scenario)
    assert [len(kernel.signatures) for kernel in kernels] == before


def test_free_flying_camera_holds_the_twist_exactly_between_ticks():
    X0 = RigidTransform(RotationMatrix(AngleAxis(0.3, [1.0, 0.0, 0.0])), [0.1, 0.2, -0.3])
    camera = FreeFlyingCamera(X0, period=0.05)
    context = camera.CreateDefaultContext()
    twist = np.array([0.1, -0.4, 0.2, 0.3, 0.0, -0.1])
    camera.get_input_port().FixValue(context, twist)
    context.SetTime(0.03)
    expected = integrate_body_twist(X0, twist, 0.03)
    np.testing.assert_allclose(camera.GetOutputPort("X_WC").Eval(context).GetAsMatrix4(), expected.GetAsMatrix4())
    pose = camera.GetOutputPort("pose").Eval(context)
    np.testing.assert_allclose(pose, expected.GetAsMatrix34().ravel())


def test_projection_noise_is_seeded_and_has_the_requested_spread():
    p_WP = np.random.default_rng(0).uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.2], (400, 3))

    def measure(seed, t):
        system = CameraProjection(p_WP, K_PAPER, 320, 200, pixel_noise=0.5, seed=seed)
        context = system.CreateDefaultContext()
        system.get_input_port().FixValue(context, RigidTransform().GetAsMatrix34().ravel())
        context.SetTime(t)
        return split_measurement(system.GetOutputPort("detections").Eval(context))[0].ravel().copy()

    truth = project(p_WP, RigidTransform(), K_PAPER)[0].ravel()
    np.testing.assert_array_equal(measure(1, 0.05), measure(1, 0.05))
    assert not np.allclose(measure(1, 0.05), measure(2, 0.05))
    assert not np.allclose(measure(1, 0.05), measure(1, 0.10))
    assert np.std(measure(1, 0.05) - truth) == pytest.approx(0.5, rel=0.1)


def test_projection_marks_points_behind_or_outside_as_not_visible():
    p_WP = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [2.0, 0.0, 1.0]])
    system = CameraProjection(p_WP, K_PAPER, 320, 200)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, RigidTransform().GetAsMatrix34().ravel())
    np.testing.assert_array_equal(split_measurement(system.GetOutputPort("detections").Eval(context))[1], [1, 0, 0])


@pytest.mark.xfail(
    strict=False,
    reason="open: after the whole suite on a cold kernel cache (a fresh clone), the estimate of this frame "
    "raises LinAlgError (non-finite values reach a linalg call); alone, in its file and with a warm cache "
    "it passes",
)
def test_pose_estimator_uses_only_the_visible_points(example2):
    rng = np.random.default_rng(5)
    p_WP = rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.4], (10, 3))
    X_WC = RigidTransform(RotationMatrix(AngleAxis(0.2, [0.0, 1.0, 0.0])), [0.1, 0.0, 0.05])
    desired = project(p_WP, RigidTransform(), K_PAPER)[0]
    pixels = project(p_WP, X_WC, K_PAPER)[0]
    spec = dataclasses.replace(servo_spec(example2), m_desired=normalize(desired, np.linalg.inv(K_PAPER)))
    estimator = PoseEstimator(spec)
    context = estimator.CreateDefaultContext()
    corrupted = pixels.copy()
    corrupted[[3, 7]] = [[1e4, -1e4], [0.0, 0.0]]  # garbage on the two missing points
    estimator.GetInputPort("prior").FixValue(context, Command.initial(10, spec.history, spec.period))  # no warm start
    visible = np.ones(10)
    visible[[3, 7]] = 0
    estimator.GetInputPort("measurement").FixValue(context, stamped(np.concatenate((corrupted.ravel(), visible)), 0.0))
    est = Estimate.from_vector(estimator.GetOutputPort("estimate").Eval(context))
    assert est.pose.status == EstimateStatus.OK
    np.testing.assert_allclose(est.pose.r, [0.0, -0.2, 0.0], atol=1e-9)
    np.testing.assert_array_equal(est.seen == CONSISTENT, visible > 0)
    visible[[0, 1]] = 0  # seven left, and no warm start: too few for a fit from scratch
    estimator.GetInputPort("measurement").FixValue(context, stamped(np.concatenate((corrupted.ravel(), visible)), 0.0))
    est = Estimate.from_vector(estimator.GetOutputPort("estimate").Eval(context))
    assert est.pose.status == EstimateStatus.TOO_FEW_POINTS


def test_the_controller_keeps_the_estimate_as_the_estimators_next_prior(example2):
    """The estimator has no state: its prior is the controller's ``command`` state, which
    holds the twist and the estimate of the last tick, whose warm start it moves."""
    example2.simulation.duration = 0.2
    servo = build_diagram(example2)
    simulator = Simulator(servo.diagram)
    context = simulator.get_context()
    estimator = servo.diagram.GetSubsystemByName("pose_estimator")
    controller = servo.diagram.GetSubsystemByName("controller")
    for t in (0.05, 0.1, 0.15):  # at each tick, before its update, then just after it
        simulator.AdvanceTo(t)
        computed = estimator.GetOutputPort("estimate").Eval(estimator.GetMyContextFromRoot(context))
        simulator.AdvanceTo(t + 0.01)
        command = controller.GetOutputPort("command").Eval(controller.GetMyContextFromRoot(context))
        kept = command[Command.ESTIMATE : Command.ESTIMATE + Estimate.size(servo.spec.n)]
        np.testing.assert_allclose(kept, computed, rtol=0, atol=1e-12)  # AdvanceTo(t) may stop a hair off t
        prior = estimator.GetInputPort("prior").Eval(estimator.GetMyContextFromRoot(context))
        np.testing.assert_array_equal(prior, command)
        twist = servo.diagram.GetOutputPort("twist").Eval(context)
        np.testing.assert_array_equal(twist, Command.split(command)[1])
        assert Estimate.from_vector(kept).warm_start is not None


def test_modes_are_logged_as_integers(example2):
    example2.simulation.duration = 2.0
    tr = simulate(example2)
    assert set(np.unique(tr.state)) <= {int(m) for m in Mode}


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_examples_run_as_pinned(name):
    """The paper's examples, free-flying and on the arm, give the pinned modes (in the same
    order, each switch within a tick) and trajectory (every 10th tick; on the arm the
    joints too) within SPREAD_MARGIN times the spread measured across CPUs' arithmetic
    (tests/data/pin_spread.json, by tests/pin_runs.py --spread). The pins are
    tests/data/pinned_runs.npz, written by tests/pin_runs.py; rewrite one only for a
    change of behaviour that is meant, and say so."""
    check_against_pins(name, pinned_run(name), np.load(DATA / "pinned_runs.npz"), tolerances())


def test_the_pins_catch_a_change_of_behaviour():
    """A rotation gain changed by one part in 10^5 moves Example 1 by more than the pins'
    tolerance: what they forgive of the arithmetic is far below a change of behaviour."""
    from drake_vs.scenario.schema import GainsConfig

    pinned = np.load(DATA / "pinned_runs.npz")
    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    gains = scenario.controller.gains
    scenario.controller.gains = GainsConfig(gains.rotation * (1 + 1e-5), gains.translation, gains.backward, gains.image)
    with pytest.raises(AssertionError, match="pose"):
        check_against_pins("example1", pin_arrays("example1", simulate(scenario)), pinned, tolerances())


def test_the_pins_hold_under_another_cpus_arithmetic():
    """The pinned examples pass with this machine's arithmetic changed as an older CPU's
    would be (pin_runs.ARITHMETIC: numba's generic target, OpenBLAS's Prescott kernels,
    numpy without its AVX loops, the C library's maths without FMA), in a process of
    their own: their last bits differ, and the pins still hold."""
    settings = arithmetic_settings()
    env = os.environ | settings[list(settings)[-1]]
    test = f"{Path(__file__).relative_to(ROOT)}::test_the_examples_run_as_pinned"
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", test],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=1800,
    )
    assert result.returncode == 0, result.stdout[-3000:]


def _same_run(a, b):
    assert len(a.time) == len(b.time)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.camera_position, b.camera_position)
    np.testing.assert_array_equal(a.omega, b.omega)


def test_a_run_until_settled_ends_once_settled_for_the_settle_time(example2):
    """It is the full run's first ticks, up to the tick at which the mode has been CONVERGED
    (or HOLD) for settle_time and two ticks more, counted on the logged ticks."""
    full = simulate(example2)
    settled = simulate(example2, until_settled=True)
    k = len(settled.time)
    assert k < len(full.time)
    np.testing.assert_array_equal(settled.state, full.state[:k])
    np.testing.assert_array_equal(settled.camera_position, full.camera_position[:k])
    # Logged row j + 1 holds the mode of tick j: the run ends at row k, whose mode is tick
    # k - 1's, once the calm stretch from its first row reaches the window.
    calm = np.isin(full.state, (Mode.CONVERGED, Mode.HOLD))
    first = k - 1  # the first tick of the calm stretch that ends the run
    while first > 0 and calm[first - 1]:
        first -= 1
    window = example2.controller.settle_time + 2 * 0.05
    assert calm[first:k].all() and first > 0
    assert full.time[k - 1] - full.time[first] >= window - 1e-9
    assert full.time[k - 2] - full.time[first] < window - 1e-9


@pytest.mark.parametrize("name, until_settled", [("example2.yaml", True), ("arm_example2.yaml", False)])
def test_a_run_is_the_same_whatever_the_stretches_between_checks(name, until_settled, monkeypatch):
    """simulate checks its stop conditions between stretches of ticks; checking at every
    tick gives the same run, to the bit, also where it ends early (settled, or the arm
    driven into a joint limit and stopped)."""
    import drake_vs.diagram as diagram

    scenario = load_scenario(DIAGRAMS / name)
    if scenario.robot is not None:  # the start of test_arm's joint-limit run
        scenario.robot.initial_joints = joint_limit_start(scenario)
    stretched = simulate(scenario, until_settled=until_settled)
    monkeypatch.setattr(diagram, "CHECK_EVERY", 1)
    every_tick = simulate(scenario, until_settled=until_settled)
    _same_run(stretched, every_tick)
    assert stretched.time[-1] < scenario.simulation.duration - 1.0  # it ended early
    if scenario.robot is not None:
        assert stretched.arm.robot_status == every_tick.arm.robot_status == CarrierStatus.STUCK
        np.testing.assert_array_equal(stretched.arm.q, every_tick.arm.q)
