import cv2
import numpy as np
import pytest
from conftest import K_PAPER, random_two_views
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core.camera import normalize, project
from drake_vs.core.estimation import (
    EssentialFit,
    EstimateStatus,
    NoiseModel,
    _reprojection,
    _sampson,
    _solve_damped,
    _tangent_basis,
    decompose_essential,
    essential_matrix,
    estimate_relative_pose,
    fit_homography,
    image_error,
    rotation_like,
    signed_parallax,
)
from drake_vs.core.rotation import nearest_rotation, rotation_exp, rotation_log
from drake_vs.scenario import servo_spec
from drake_vs.scenario.quantities import initial_pose, target_points, true_intrinsics

K_INV = np.linalg.inv(K_PAPER)


def _rotation(r):
    angle = np.linalg.norm(r)
    return RotationMatrix(AngleAxis(angle, r / angle)).matrix() if angle > 0 else np.eye(3)


def _turn(angle, axis) -> RotationMatrix:
    """The rotation by angle [rad] about axis (3,), any length."""
    return RotationMatrix(AngleAxis(angle, np.asarray(axis, float) / np.linalg.norm(axis)))


def _angle_between(R1, R2):
    return np.linalg.norm(rotation_log(R1.T @ R2))


def _two_views_of(p_WP, X_WC):
    pixels, _ = project(p_WP, X_WC, K_PAPER)
    desired, _ = project(p_WP, RigidTransform(), K_PAPER)
    return normalize(pixels, K_INV), normalize(desired, K_INV)


def _linear_8_point(m, m_desired):
    """The plain normalised 8-point estimate, without refinement or model choice."""
    _, U, Vt = essential_matrix(m, m_desired, 1e-12)
    return decompose_essential(U, Vt, m, m_desired)


@pytest.mark.parametrize("n", [8, 9, 32, 128, 512])
def test_recovers_r_and_t_direction_exactly(rng, n):
    for _ in range(25):
        views = random_two_views(rng, n)
        pose = estimate_relative_pose(views.m, views.m_desired, K_PAPER)
        assert pose.status == EstimateStatus.OK
        np.testing.assert_allclose(_rotation(pose.r), _rotation(views.r), atol=1e-9)
        np.testing.assert_allclose(pose.r, views.r, atol=1e-9)
        np.testing.assert_allclose(pose.t_dir, views.t_dir, atol=1e-9)
        assert pose.residual_px < 1e-6
        assert pose.parallax > 0


def test_agrees_with_opencv_on_exact_correspondences(rng):
    for _ in range(20):
        views = random_two_views(rng, 12, max_angle=1.2)
        E, _ = cv2.findEssentialMat(views.desired_pixels, views.pixels, K_PAPER, method=cv2.RANSAC, threshold=1e-3)
        _, R, t, _ = cv2.recoverPose(E[:3], views.desired_pixels, views.pixels, K_PAPER)
        pose = estimate_relative_pose(views.m, views.m_desired, K_PAPER)
        np.testing.assert_allclose(_rotation(pose.r), R, atol=1e-8)
        np.testing.assert_allclose(pose.t_dir, t.ravel(), atol=1e-8)


def test_is_as_close_to_the_truth_as_opencv_under_pixel_noise(rng):
    """OpenCV's essential matrix (LMedS) and ours on the same noisy views: ours is as
    close to the true rotation and direction, in the median and at worst."""
    ours, theirs = [], []
    for _ in range(20):
        views = random_two_views(rng, 40, max_angle=1.2)
        noisy = views.pixels + rng.normal(scale=0.3, size=views.pixels.shape)
        E, _ = cv2.findEssentialMat(views.desired_pixels, noisy, K_PAPER, method=cv2.LMEDS)
        _, R, t, _ = cv2.recoverPose(E[:3], views.desired_pixels, noisy, K_PAPER)
        pose = estimate_relative_pose(normalize(noisy, K_INV), views.m_desired, K_PAPER, pixel_noise=0.3)
        assert pose.status == EstimateStatus.OK
        truth = _rotation(views.r)
        ours.append((_angle_between(_rotation(pose.r), truth), np.arccos(np.clip(pose.t_dir @ views.t_dir, -1, 1))))
        theirs.append((_angle_between(R, truth), np.arccos(np.clip(t.ravel() @ views.t_dir, -1, 1))))
    ours, theirs = np.array(ours), np.array(theirs)
    assert np.all(np.median(ours, axis=0) <= 1.05 * np.median(theirs, axis=0))
    assert np.all(ours.max(axis=0) <= 1.05 * theirs.max(axis=0))
    assert ours[:, 0].max() < 0.02 and ours[:, 1].max() < 0.1  # rad


def test_the_refinement_beats_the_linear_8_point_under_noise(rng):
    """Over many noisy 8-point views, the refined estimate's rotation and direction errors
    are smaller than the linear solution's, in the median and in the tail."""
    linear, refined = [], []
    for _ in range(300):
        views = random_two_views(rng, 8, max_angle=0.6)
        m = normalize(views.pixels + rng.normal(scale=0.5, size=views.pixels.shape), K_INV)
        R, t = _linear_8_point(m, views.m_desired)
        pose = estimate_relative_pose(m, views.m_desired, K_PAPER, pixel_noise=0.5)
        truth_R, truth_t = _rotation(views.r), views.t_dir
        linear.append((_angle_between(R, truth_R), np.arccos(np.clip(abs(t @ truth_t), -1, 1))))
        if pose.status == EstimateStatus.OK:
            t_refined = pose.t_dir
        else:  # the essential fit that was not reported still carries the direction
            t_refined = pose.essential.t_dir
        refined.append(
            (_angle_between(_rotation(pose.r), truth_R), np.arccos(np.clip(abs(t_refined @ truth_t), -1, 1)))
        )
    linear, refined = np.array(linear), np.array(refined)
    for quantile in (50, 90):
        assert np.all(np.percentile(refined, quantile, axis=0) < 0.8 * np.percentile(linear, quantile, axis=0))


def test_pure_rotation_reports_no_translation_and_still_estimates_r():
    rng = np.random.default_rng(1)
    p_WP = rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.4], (10, 3))
    m, m_desired = _two_views_of(p_WP, RigidTransform(_turn(0.4, [0.0, 0.6, 0.8]), [0, 0, 0]))
    pose = estimate_relative_pose(m, m_desired, K_PAPER)
    assert pose.status == EstimateStatus.NO_TRANSLATION
    np.testing.assert_allclose(pose.r, -0.4 * np.array([0.0, 0.6, 0.8]), atol=1e-9)
    np.testing.assert_array_equal(pose.t_dir, np.zeros(3))
    assert pose.parallax == 0.0


def test_rotation_only_is_chosen_at_the_goal_under_noise_and_is_more_accurate():
    """At t = 0 with a rotation left, noisy views are reported as a rotation (false
    translations at about the test's significance), and the rotation-only fit is closer
    to the truth than the essential fit's rotation."""
    rng = np.random.default_rng(5)
    p_WP = rng.uniform([-0.2, -0.15, 0.65], [0.2, 0.15, 0.95], (8, 3))
    X_WC = RigidTransform(_turn(0.05, [0.3, -0.9, 0.3]), [0.0, 0.0, 0.0])
    pixels, _ = project(p_WP, X_WC, K_PAPER)
    desired, _ = project(p_WP, RigidTransform(), K_PAPER)
    truth = X_WC.rotation().inverse().matrix()
    statuses, reported, essential = [], [], []
    for _ in range(400):
        m = normalize(pixels + rng.normal(scale=0.25, size=pixels.shape), K_INV)
        pose = estimate_relative_pose(m, normalize(desired, K_INV), K_PAPER, pixel_noise=0.25)
        statuses.append(pose.status)
        reported.append(_angle_between(_rotation(pose.r), truth))
        essential.append(_angle_between(pose.essential.R_CW, truth))
    statuses = np.array(statuses)
    assert np.mean(statuses == EstimateStatus.NO_TRANSLATION) > 0.95
    assert np.median(reported) < 0.5 * np.median(essential)


def test_the_near_start_of_example_2_is_estimated_to_a_few_degrees(example2_points):
    """The start 0.23 m and 21 deg from the goal with Example 2's 8 points at 0.25 px (the
    linear 8-point solution alone: rotation error median 2.1 deg, 90th percentile 7.6 deg,
    direction 90th percentile 38 deg): the translation is reported every time."""
    X_WC = RigidTransform(_turn(0.374, [0.2, -0.3, 0.1]), [0.1, -0.05, -0.2])
    pixels, _ = project(example2_points, X_WC, K_PAPER)
    m_desired = normalize(project(example2_points, RigidTransform(), K_PAPER)[0], K_INV)
    truth_R, t = X_WC.rotation().inverse().matrix(), X_WC.inverse().translation() / np.linalg.norm(X_WC.translation())
    rotation, direction = [], []
    rng = np.random.default_rng(8)
    for _ in range(300):
        m = normalize(pixels + rng.normal(scale=0.25, size=pixels.shape), K_INV)
        pose = estimate_relative_pose(m, m_desired, K_PAPER, pixel_noise=0.25)
        assert pose.status == EstimateStatus.OK
        rotation.append(_angle_between(_rotation(pose.r), truth_R))
        direction.append(np.arccos(np.clip(pose.t_dir @ t, -1, 1)))
    assert np.degrees(np.median(rotation)) < 1.0 and np.degrees(np.percentile(rotation, 90)) < 2.5
    assert np.degrees(np.median(direction)) < 3.0 and np.degrees(np.percentile(direction, 90)) < 6.0


def test_identical_views_report_no_motion():
    rng = np.random.default_rng(2)
    desired, _ = project(rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.4], (8, 3)), RigidTransform(), K_PAPER)
    m = normalize(desired, K_INV)
    pose = estimate_relative_pose(m, m, K_PAPER)
    assert pose.status == EstimateStatus.NO_TRANSLATION
    np.testing.assert_allclose(pose.r, np.zeros(3), atol=1e-12)


def test_a_translation_of_a_micrometre_with_rotation_left_still_gives_the_rotation():
    """Where the translation has converged before the rotation, the 8-point system is
    rank-deficient: the estimate is the rotation, never DEGENERATE."""
    rng = np.random.default_rng(7)
    p_WP = rng.uniform([-0.2, -0.15, 0.65], [0.2, 0.15, 0.95], (8, 3))
    X_WC = RigidTransform(_turn(0.12, [0.6, 0.0, 0.8]), [1e-6, -1e-6, 0.0])
    for prior in (None, EssentialFit(np.eye(3), np.array([1.0, 0.0, 0.0]), 0.0)):
        pose = estimate_relative_pose(*_two_views_of(p_WP, X_WC), K_PAPER, prior=prior)
        assert pose.status in (EstimateStatus.OK, EstimateStatus.NO_TRANSLATION)
        np.testing.assert_allclose(pose.r, -0.12 * np.array([0.6, 0.0, 0.8]), atol=1e-5)


MOVED = RigidTransform(_turn(0.3, [0.0, 1.0, 0.0]), [0.15, -0.05, 0.1])


def test_symmetric_cube_is_degenerate():
    cube = np.array([[x, y, z] for x in (-0.2, 0.2) for y in (-0.2, 0.2) for z in (0.9, 1.3)])
    pose = estimate_relative_pose(*_two_views_of(cube, MOVED), K_PAPER)
    assert pose.status == EstimateStatus.DEGENERATE
    np.testing.assert_array_equal(pose.r, np.zeros(3))


def test_coplanar_points_are_degenerate():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.3, 0.3, (10, 2))
    plane = np.column_stack((xy, 1.0 + 0.2 * xy[:, 0] - 0.1 * xy[:, 1]))
    assert estimate_relative_pose(*_two_views_of(plane, MOVED), K_PAPER).status == EstimateStatus.DEGENERATE


def test_fewer_than_eight_points():
    rng = np.random.default_rng(4)
    m, m_desired = _two_views_of(rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.4], (7, 3)), MOVED)
    assert estimate_relative_pose(m, m_desired, K_PAPER).status == EstimateStatus.TOO_FEW_POINTS


def test_a_prior_keeps_the_estimate_consistent_in_time(rng):
    """Near the goal, where the essential matrix is weak, starting from the previous
    estimate keeps the direction of t closer to it than a restart from scratch."""
    p_WP = rng.uniform([-0.2, -0.15, 0.65], [0.2, 0.15, 0.95], (8, 3))
    X_WC = RigidTransform(_turn(0.02, [0.0, 1.0, 0.0]), [0.01, 0.005, -0.01])
    pixels, _ = project(p_WP, X_WC, K_PAPER)
    m_desired = normalize(project(p_WP, RigidTransform(), K_PAPER)[0], K_INV)
    truth = EssentialFit(X_WC.rotation().inverse().matrix(), X_WC.inverse().translation() / 0.015, 0.0)
    truth = EssentialFit(truth.R_CW, truth.t_dir / np.linalg.norm(truth.t_dir), 0.0)
    gaps = {None: [], "prior": []}
    for _ in range(200):
        m = normalize(pixels + rng.normal(scale=0.25, size=pixels.shape), K_INV)
        for key, prior in ((None, None), ("prior", truth)):
            fit = estimate_relative_pose(m, m_desired, K_PAPER, 0.25, prior).essential
            gaps[key].append(np.arccos(np.clip(abs(fit.t_dir @ truth.t_dir), -1, 1)))
    assert np.percentile(gaps["prior"], 90) < np.percentile(gaps[None], 90)


def test_the_sampson_and_reprojection_jacobians_match_finite_differences(rng):
    views = random_two_views(rng, 8, max_angle=0.5)
    m = views.m + rng.normal(scale=0.003, size=views.m.shape)
    R, t = _linear_8_point(m, views.m_desired)
    noise = NoiseModel.of(K_PAPER, 0.0)
    K2, A = noise.K2, noise.A
    e, J = np.empty(8), np.empty((8, 5))
    B = _tangent_basis(t)
    _sampson(R, t, B, m, views.m_desired, A, e, J)
    r, Jr = np.empty(16), np.empty((16, 3))
    _reprojection(R, m, views.m_desired, K2, r, Jr)
    h = 1e-7
    for k in range(5):
        step = np.zeros(5)
        step[k] = h
        t_k = t + step[3] * B[0] + step[4] * B[1]
        t_k /= np.linalg.norm(t_k)
        e_k = np.empty(8)
        _sampson(rotation_exp(step[:3]) @ R, t_k, _tangent_basis(t_k), m, views.m_desired, A, e_k, np.empty((8, 5)))
        np.testing.assert_allclose((e_k - e) / h, J[:, k], rtol=1e-4, atol=1e-3 * np.abs(J).max())
        if k < 3:
            r_k = np.empty(16)
            _reprojection(rotation_exp(step[:3]) @ R, m, views.m_desired, K2, r_k, np.empty((16, 3)))
            np.testing.assert_allclose((r_k - r) / h, Jr[:, k], rtol=1e-4, atol=1e-3 * np.abs(Jr).max())


def test_the_sampson_residual_is_the_pixel_distance_to_the_epipolar_line(rng):
    """For a point displaced off its epipolar line by d px (the desired view exact), the
    Sampson residual is d to first order."""
    views = random_two_views(rng, 8)
    R, t = _rotation(views.r), views.t_dir
    E = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]]) @ R
    noise = NoiseModel.of(K_PAPER, 0.0)
    A = noise.A
    for i in range(8):
        line = E @ np.append(views.m_desired[i], 1.0)  # in normalised coordinates of the current view
        normal_px = A.T @ line[:2]  # the line's normal in pixels
        pixels = views.pixels.copy()
        pixels[i] += 0.01 * normal_px / np.linalg.norm(normal_px)
        e = np.empty(8)
        _sampson(R, t, _tangent_basis(t), normalize(pixels, K_INV), views.m_desired, A, e, np.empty((8, 5)))
        assert abs(e[i]) == pytest.approx(0.01, rel=1e-3)


def test_the_signed_parallax_is_positive_for_the_truth_and_vanishes_with_t(rng):
    p_WP = rng.uniform([-0.2, -0.15, 0.65], [0.2, 0.15, 0.95], (8, 3))
    R_WC = _turn(0.5, [0.2, 1.0, 0.1])
    previous = np.inf
    for scale in (0.3, 0.1, 0.01, 1e-4):
        X_WC = RigidTransform(R_WC, scale * np.array([0.6, -0.3, 0.2]))
        m, m_desired = _two_views_of(p_WP, X_WC)
        t = X_WC.inverse().translation() / np.linalg.norm(X_WC.translation())
        R_CW = R_WC.inverse().matrix()
        parallax, lowest, highest = signed_parallax(R_CW, t, m, m_desired)
        assert 0 < lowest <= parallax <= highest and parallax < previous  # every angle positive
        flipped, flipped_lowest, flipped_highest = signed_parallax(R_CW, -t, m, m_desired)
        assert flipped == pytest.approx(-parallax)
        assert flipped_lowest == pytest.approx(-highest) and flipped_highest == pytest.approx(-lowest)
        previous = parallax
    assert previous < 1e-3


def test_rotation_exp_and_log_are_inverse_and_agree_with_drake(rng):
    for angle in (0.0, 1e-10, 1e-4, 0.5, 2.0, np.pi - 1e-3, np.pi - 1e-9):
        axis = rng.normal(size=3)
        w = angle * axis / np.linalg.norm(axis)
        R = rotation_exp(w)
        expected = RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis))).matrix()
        np.testing.assert_allclose(R, expected, atol=1e-12)
        np.testing.assert_allclose(rotation_log(R), w, atol=1e-7 if angle > 3 else 1e-12)


def test_nearest_rotation_is_kabsch_through_the_svd(rng):
    """Newton's polar iteration (det > 0) and the SVD branch (det <= 0) both give U diag(1, 1,
    det(U V^T)) V^T, the rotation maximising trace(R^T H): for the near-rotations the rotation
    fit meets (bearing sums: one large and two small singular values), for general matrices
    up to a condition number of 1e4, and for reflections and singular matrices."""

    def kabsch(H):
        U, _, Vt = np.linalg.svd(H)
        return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt

    cases = [np.diag([1.0, 1.0, 0.0]), np.diag([2.0, 1.0, -0.5]), -np.eye(3), np.eye(3)]
    for _ in range(300):
        turn = rotation_exp(rng.normal(size=3))
        cases.append(turn @ np.diag([8.0, 0.3, 0.2]) * rng.uniform(0.1, 10.0))
        cases.append(rng.normal(size=(3, 3)) @ np.diag(10.0 ** rng.uniform(-2.0, 2.0, 3)))
    negative = 0
    for H in cases:
        R = nearest_rotation(H)
        negative += np.linalg.det(H) <= 0
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R, kabsch(H), atol=1e-9)
        assert np.trace(R.T @ H) >= np.trace(kabsch(H).T @ H) - 1e-9 * np.abs(H).sum()
    assert 100 < negative < 400  # both branches ran


def test_image_error_is_the_mean_point_distance():
    m = np.array([[0.0, 0.0], [3.0, 4.0]])
    m_desired = np.zeros((2, 2))
    assert image_error(m, m_desired) == pytest.approx(2.5)
    assert image_error(m, m_desired, squared=True) == pytest.approx(12.5)


def test_with_a_wrong_k_hat_the_estimate_stays_physical():
    """With K_hat 20 % off, the lowest Sampson minimum can put a point behind a camera (59
    deg from the true rotation here); the estimate is the physical fit instead."""
    from conftest import DIAGRAMS

    from drake_vs.sweep import Trial, load_sweep, trial_scenario

    sweep, bases = load_sweep(DIAGRAMS / "sweep_calibration.yaml")

    base = bases[""]
    scenario = trial_scenario(base, sweep, Trial(13, "switching", 0.2, 0.0, 0))
    spec = servo_spec(scenario)
    X_WC = initial_pose(scenario)
    m = normalize(project(target_points(scenario), X_WC, true_intrinsics(scenario))[0], spec.K_hat_inv)
    pose = estimate_relative_pose(m, spec.m_desired, spec.K_hat)
    assert pose.status == EstimateStatus.OK
    assert signed_parallax(pose.essential.R_CW, pose.t_dir, m, spec.m_desired)[1] > 0  # every point in front
    assert _angle_between(_rotation(pose.r), X_WC.rotation().inverse().matrix()) < np.radians(30)


def test_the_damped_solve_is_the_linear_solve_it_replaces(rng):
    for k in (3, 5):
        J = rng.normal(size=(8, k))
        H, g = J.T @ J, rng.normal(size=k)
        for damping, ridge in ((0.0, 1e-12), (1e-3, 1e-15), (10.0, 1e-11)):
            expected = np.linalg.solve(H + damping * np.diag(np.diag(H)) + ridge * np.eye(k), g)
            np.testing.assert_allclose(_solve_damped(H, g, damping, ridge), expected, rtol=1e-10)


K_WRONG = np.array([[352.0, 0.0, 150.0], [0.0, 185.0, 108.0], [0.0, 0.0, 1.0]])  # 10 % off in f, 10 px in c


@pytest.mark.parametrize("angle, axis", [(1.2, [0.0, 0.0, 1.0]), (0.21, [0.0, 1.0, 0.0]), (0.7, [0.3, -0.5, 0.8])])
def test_a_rotation_through_a_wrong_k_hat_is_the_nearest_rotation_of_its_homography(angle, axis, example2_points):
    """Without parallax the true views are related by K R K^-1, the points normalised
    through K_hat by G = K_hat^-1 K R K^-1 K_hat (closed form): the estimate is the rotation
    nearest G, and with K_hat exact it is R itself."""
    X_WC = RigidTransform(_turn(angle, axis), [0.0, 0.0, 0.0])
    pixels, _ = project(example2_points, X_WC, K_PAPER)
    desired, _ = project(example2_points, RigidTransform(), K_PAPER)
    K_wrong_inv = np.linalg.inv(K_WRONG)
    m, m_desired = normalize(pixels, K_wrong_inv), normalize(desired, K_wrong_inv)
    R_CW = X_WC.rotation().inverse().matrix()
    G = K_wrong_inv @ K_PAPER @ R_CW @ np.linalg.inv(K_PAPER) @ K_WRONG
    fitted, cost = fit_homography(m, m_desired, np.diag([352.0, 185.0]))
    np.testing.assert_allclose(fitted, G / np.cbrt(np.linalg.det(G)), atol=1e-9)
    assert cost < 1e-12 and rotation_like(fitted)
    pose = estimate_relative_pose(m, m_desired, K_WRONG)
    assert pose.status == EstimateStatus.HOMOGRAPHY and not pose.t_dir.any()
    np.testing.assert_allclose(_rotation(pose.r), nearest_rotation(G / np.cbrt(np.linalg.det(G))), atol=1e-9)
    # The error is K_hat's times the rotation: a fraction of it, and none at the goal.
    assert _angle_between(_rotation(pose.r), R_CW) < 0.25 * angle
    exact = estimate_relative_pose(normalize(pixels, K_INV), normalize(desired, K_INV), K_PAPER)
    assert exact.status == EstimateStatus.NO_TRANSLATION
    np.testing.assert_allclose(exact.r, rotation_log(R_CW), atol=1e-9)


def test_a_homography_is_no_rotation_with_translation_or_of_coplanar_points_moved(example2_points):
    """Non-coplanar points moved by a translation fit no homography; coplanar points moved
    far fit one that no rotation is similar to: both stay degenerate without an essential
    matrix, never a rotation."""
    X_WC = RigidTransform(_turn(0.3, [0.0, 1.0, 0.0]), [0.05, 0.0, 0.0])
    pixels, _ = project(example2_points, X_WC, K_PAPER)
    desired, _ = project(example2_points, RigidTransform(), K_PAPER)
    G, cost = fit_homography(normalize(pixels, K_INV), normalize(desired, K_INV), np.diag([320.0, 200.0]))
    assert cost > 1.0  # px^2: parallax
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.3, 0.3, (10, 2))
    plane = np.column_stack((xy, 1.0 + 0.2 * xy[:, 0] - 0.1 * xy[:, 1]))
    pose = estimate_relative_pose(*_two_views_of(plane, MOVED), K_WRONG)
    assert pose.status == EstimateStatus.DEGENERATE
    G, cost = fit_homography(*_two_views_of(plane, MOVED), np.diag([352.0, 185.0]))
    assert cost < 1e-12 and not rotation_like(G)
