"""Visual predictive control (core.laws.vpc): its prediction against the true motion,
its constraints at the solution, its fallback, the paper's examples, bad parameters and
its kernels compiled before a run."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from test_laws import EXAMPLE2, _first_view, _scenario, compiles_nothing_more, refused_in_one_line

from drake_vs.core.laws import find_law, vpc
from drake_vs.core.motion import integrate_body_twist
from drake_vs.core.rotation import rotation_from_exponential
from drake_vs.core.switching import Mode
from drake_vs.diagram import simulate
from drake_vs.results.summary import summarize
from drake_vs.scenario import servo_spec
from drake_vs.scenario.quantities import desired_view, target_points


def test_vpc_is_registered_and_filtered_like_any_law():
    assert find_law("vpc") is vpc.LAW and find_law("cbf_vpc").filters == "vpc"
    assert servo_spec(_scenario(law="cbf_vpc")).barrier is not None


def test_vpc_predicts_the_true_projection_over_its_horizon():
    """The global model with the true pose is the exact motion; the local one (the
    interaction matrix, a tick at a time) is first order: its error halves with the period."""
    s = _scenario()
    X_WC = RigidTransform(rotation_from_exponential([0.1, -0.2, 0.05]), [0.05, -0.02, -0.1])
    p_WP = target_points(s)
    X_CW = X_WC.inverse()
    P = (X_CW.rotation().matrix() @ p_WP.T).T + X_CW.translation()
    plan = np.array([[0.05, -0.1, 0.08, 0.02, -0.01, 0.03], [-0.02, 0.04, 0.1, -0.03, 0.02, 0.01]])
    horizon, period = 10, 0.05
    predicted = vpc.predict(P, plan, horizon, period, 0)
    X = X_WC
    for j in range(horizon):
        X = integrate_body_twist(X, plan[min(j, 1)], period)
        truth = (X.inverse().rotation().matrix() @ p_WP.T).T + X.inverse().translation()
        np.testing.assert_allclose(predicted[j], truth, atol=1e-12)
    errors = []
    for dt in (0.05, 0.025):
        ticks = round(horizon * period / dt)
        local = vpc.predict(P, plan[:1], ticks, dt, 1)[-1]
        exact = vpc.predict(P, plan[:1], ticks, dt, 0)[-1]
        errors.append(np.max(np.abs(local[:, :2] / local[:, 2:] - exact[:, :2] / exact[:, 2:])))
    assert 0 < errors[1] < 0.6 * errors[0] and errors[0] < 2e-3  # normalised units: under 1 px


def test_vpc_keeps_its_constraints_at_the_solution():
    """The camera turned so that the view lies 30 px left of the desired one, and an
    85 px margin, which the desired view's rightmost point (76 px from the right side)
    breaks: the plan's predicted points keep the margin at every tick (the leftmost, 64
    px in, no closer than now), and its twists their bounds."""
    s = _scenario(law="vpc")
    s.controller.vpc = vpc.VpcConfig(margin=85.0)
    s.initial_camera.rotation = [0.0, 30.0 / 320.0, 0.0]
    s.initial_camera.position = [0.0, 0.0, 0.0]
    spec, view = _first_view(s)
    assert view.pixels[:, 0].max() < 320.0 - 95.0 and desired_view(s)[:, 0].max() > 320.0 - 80.0
    p = spec.params
    P, args = vpc._problem(spec, p, view)
    mode, twist, memory = vpc.step(spec, p, view, vpc.LAW.first_memory(spec.n, p))
    assert mode == Mode.S1 and memory[p.memory.has_plan.fixed] == 1.0
    plan = np.vstack((twist, memory[p.memory.plan.slice(0)].reshape(-1, 6)[:-1]))
    lower, upper = vpc.bounds(view.pixels, view.visible, p.config.horizon, 320.0, 200.0, p.config.margin)
    predicted = vpc._terms(P, plan, *args)[1].ravel()
    tolerance = vpc.CHECK_TOLERANCE_PX
    assert np.all(predicted >= lower - tolerance) and np.all(predicted <= upper + tolerance)
    assert np.min(predicted - lower) < 1.0  # the margin binds: the goal lies beyond it
    assert np.all(np.abs(plan) <= np.tile(np.repeat(vpc.VPC_MAX_TWIST, 3), 2).reshape(2, 6) + 1e-9)


def test_vpc_falls_back_to_backward_motion_when_its_qp_fails(monkeypatch):
    s = _scenario(law="vpc")
    spec, view = _first_view(s)
    monkeypatch.setattr(vpc.PlanQP, "solve", lambda self, *args: None)
    p = spec.params
    mode, twist, memory = vpc.step(spec, p, view, vpc.LAW.first_memory(spec.n, p))
    assert mode == Mode.FALLBACK
    assert twist[5] < 0 and np.all(twist[:5] == 0)  # law (5): every point toward the principal point
    assert memory[p.memory.has_plan.fixed] == 0.0  # the plan is dropped


@pytest.mark.parametrize("name", ["example1.yaml", "example2.yaml"])
def test_vpc_keeps_every_point_and_converges_on_the_papers_examples(name):
    s = _scenario(name, law="vpc")
    summary = summarize(simulate(s), s)
    assert summary["fov_kept"] and summary["converged"]
    assert summary["min_margin_px"] >= min(5.0, 5.6) - vpc.CHECK_TOLERANCE_PX - 0.5


@pytest.mark.parametrize(
    "text, expected",
    [
        (EXAMPLE2.replace("law: switching", "law: vpc\n  vpc: {horizon: 0}"), "controller.vpc: horizon"),
        (EXAMPLE2.replace("law: switching", "law: vpc\n  vpc: {margin: -1}"), "controller.vpc: margin"),
        (EXAMPLE2.replace("law: switching", "law: vpc\n  vpc: {model: magic}"), "controller.vpc: model"),
        (EXAMPLE2.replace("law: switching", "law: vpc\n  vpc: {max_twist: [0.1]}"), "controller.max_twist must be"),
        (EXAMPLE2.replace("law: switching", "law: vpc\n  vpc: {solver: magic}"), "solver one of osqp, snopt"),
    ],
)
def test_bad_vpc_parameters_get_one_line_and_exit_2(tmp_path, text, expected):
    refused_in_one_line(tmp_path, text, expected)


def test_a_vpc_run_compiles_no_kernel_that_the_start_check_did_not():
    from drake_vs.core import layout, servo

    kernels = (servo._estimate, servo.brought_forward, layout.span, vpc.predict, vpc._terms, vpc.linearised, vpc.bounds)
    compiles_nothing_more(_scenario(law="vpc"), kernels)
