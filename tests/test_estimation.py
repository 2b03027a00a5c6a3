import cv2
import numpy as np
import pytest
from conftest import K_PAPER, random_two_views
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.camera import normalize, project
from drake_vs.estimation import EstimateStatus, estimate_relative_pose, image_error

K_INV = np.linalg.inv(K_PAPER)


def _rotation(r):
    angle = np.linalg.norm(r)
    return RotationMatrix(AngleAxis(angle, r / angle)).matrix()


@pytest.mark.parametrize("n", [8, 9, 32, 128, 512])
def test_recovers_r_and_t_direction_exactly(rng, n):
    for _ in range(25):
        views = random_two_views(rng, n)
        pose = estimate_relative_pose(views.m, views.m_desired)
        assert pose.status == EstimateStatus.OK
        np.testing.assert_allclose(_rotation(pose.r), _rotation(views.r), atol=1e-9)
        np.testing.assert_allclose(pose.r, views.r, atol=1e-9)
        np.testing.assert_allclose(pose.t_dir, views.t_dir, atol=1e-9)


def test_agrees_with_opencv_on_exact_correspondences(rng):
    for _ in range(20):
        views = random_two_views(rng, 12, max_angle=1.2)
        E, _ = cv2.findEssentialMat(views.desired_pixels, views.pixels, K_PAPER, method=cv2.RANSAC, threshold=1e-3)
        _, R, t, _ = cv2.recoverPose(E[:3], views.desired_pixels, views.pixels, K_PAPER)
        pose = estimate_relative_pose(views.m, views.m_desired)
        np.testing.assert_allclose(_rotation(pose.r), R, atol=1e-8)
        np.testing.assert_allclose(pose.t_dir, t.ravel(), atol=1e-8)


def test_agrees_with_opencv_under_pixel_noise(rng):
    for _ in range(20):
        views = random_two_views(rng, 40, max_angle=1.2)
        noisy = views.pixels + rng.normal(scale=0.3, size=views.pixels.shape)
        E, _ = cv2.findEssentialMat(views.desired_pixels, noisy, K_PAPER, method=cv2.LMEDS)
        _, R, t, _ = cv2.recoverPose(E[:3], views.desired_pixels, noisy, K_PAPER)
        pose = estimate_relative_pose(normalize(noisy, K_INV), views.m_desired)
        rotation_gap = RotationMatrix(_rotation(pose.r).T @ R).ToAngleAxis().angle()
        assert rotation_gap < 0.02
        assert np.dot(pose.t_dir, t.ravel()) > np.cos(0.1)
        # and both are near the truth
        assert np.linalg.norm(pose.r - views.r) < 0.02


def test_pure_rotation_reports_no_translation_and_still_estimates_r():
    rng = np.random.default_rng(1)
    p_WP = rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.4], (10, 3))
    R_WC = RotationMatrix(AngleAxis(0.4, [0.0, 0.6, 0.8]))
    pixels, _ = project(p_WP, RigidTransform(R_WC, [0, 0, 0]), K_PAPER)
    desired, _ = project(p_WP, RigidTransform(), K_PAPER)
    pose = estimate_relative_pose(normalize(pixels, K_INV), normalize(desired, K_INV))
    assert pose.status == EstimateStatus.NO_TRANSLATION
    np.testing.assert_allclose(pose.r, -0.4 * np.array([0.0, 0.6, 0.8]), atol=1e-9)
    np.testing.assert_array_equal(pose.t_dir, np.zeros(3))


def test_identical_views_report_no_motion():
    rng = np.random.default_rng(2)
    desired, _ = project(rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.4], (8, 3)), RigidTransform(), K_PAPER)
    m = normalize(desired, K_INV)
    pose = estimate_relative_pose(m, m)
    assert pose.status == EstimateStatus.NO_TRANSLATION
    np.testing.assert_allclose(pose.r, np.zeros(3), atol=1e-12)


def _two_views_of(p_WP, X_WC):
    pixels, _ = project(p_WP, X_WC, K_PAPER)
    desired, _ = project(p_WP, RigidTransform(), K_PAPER)
    return normalize(pixels, K_INV), normalize(desired, K_INV)


MOVED = RigidTransform(RotationMatrix(AngleAxis(0.3, [0.0, 1.0, 0.0])), [0.15, -0.05, 0.1])


def test_symmetric_cube_is_degenerate():
    cube = np.array([[x, y, z] for x in (-0.2, 0.2) for y in (-0.2, 0.2) for z in (0.9, 1.3)])
    pose = estimate_relative_pose(*_two_views_of(cube, MOVED))
    assert pose.status == EstimateStatus.DEGENERATE
    np.testing.assert_array_equal(pose.r, np.zeros(3))


def test_coplanar_points_are_degenerate():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.3, 0.3, (10, 2))
    plane = np.column_stack((xy, 1.0 + 0.2 * xy[:, 0] - 0.1 * xy[:, 1]))
    assert estimate_relative_pose(*_two_views_of(plane, MOVED)).status == EstimateStatus.DEGENERATE


def test_fewer_than_eight_points():
    rng = np.random.default_rng(4)
    m, m_desired = _two_views_of(rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.4], (7, 3)), MOVED)
    assert estimate_relative_pose(m, m_desired).status == EstimateStatus.TOO_FEW_POINTS


def test_image_error_is_the_mean_point_distance():
    m = np.array([[0.0, 0.0], [3.0, 4.0]])
    m_desired = np.zeros((2, 2))
    assert image_error(m, m_desired) == pytest.approx(2.5)
    assert image_error(m, m_desired, squared=True) == pytest.approx(12.5)
