import numpy as np
import pytest
from conftest import K_PAPER
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core.camera import (
    border_distance,
    interaction_matrix,
    measure,
    normalize,
    normalize_visible,
    point_velocity_rotation,
    point_velocity_translation,
    project,
    project_poses,
)
from drake_vs.core.motion import body_twist, integrate_body_twist


def test_projection_matches_hand_computed_pixels():
    p_WP = np.array([[0.0, 0.0, 1.0], [0.1, -0.2, 2.0], [-0.5, 0.25, 0.5]])
    pixels, depths = project(p_WP, RigidTransform(), K_PAPER)
    # u = 320 x/z + 160, v = 200 y/z + 100
    np.testing.assert_allclose(pixels, [[160, 100], [176, 80], [-160, 200]], atol=1e-12)
    np.testing.assert_allclose(depths, [1.0, 2.0, 0.5])


def test_projection_from_a_moved_camera():
    # A camera at the origin turned +90 deg about y looks along world +x.
    X_WC = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [0.0, 0.0, 0.0])
    pixels, depths = project(np.array([[1.0, 0.0, 0.0], [1.0, 0.5, 0.0]]), X_WC, K_PAPER)
    np.testing.assert_allclose(depths, [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(pixels, [[160, 100], [160, 200]], atol=1e-9)
    # A camera 1 m behind the origin sees (0.5, 0, 1) at depth 2.
    X_WC = RigidTransform([0.0, 0.0, -1.0])
    pixels, depths = project(np.array([[0.5, 0.0, 1.0]]), X_WC, K_PAPER)
    np.testing.assert_allclose(depths, [2.0])
    np.testing.assert_allclose(pixels, [[240, 100]])


def test_projecting_many_poses_at_once_is_projecting_each(rng):
    p_WP = rng.uniform([-0.3, -0.3, 0.5], [0.3, 0.3, 1.5], (8, 3))
    poses = [RigidTransform(RotationMatrix(AngleAxis(rng.uniform(0, 1), [0.6, 0.0, 0.8])), rng.normal(size=3) * 0.1)]
    poses += [RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [0.0, 0.0, 0.0]), RigidTransform()]
    R_WC = np.array([X.rotation().matrix() for X in poses])
    p_WC = np.array([X.translation() for X in poses])
    pixels, depths = project_poses(p_WP, R_WC, p_WC, K_PAPER)
    assert pixels.shape == (3, 8, 2) and depths.shape == (3, 8)
    for k, X_WC in enumerate(poses):
        expected_pixels, expected_depths = project(p_WP, X_WC, K_PAPER)
        np.testing.assert_array_equal(pixels[k], expected_pixels)  # the same arithmetic, to the bit
        np.testing.assert_array_equal(depths[k], expected_depths)
    empty = project_poses(p_WP, np.empty((0, 3, 3)), np.empty((0, 3)), K_PAPER)
    assert empty[0].shape == (0, 8, 2) and empty[1].shape == (0, 8)


def test_normalize_inverts_the_intrinsics():
    pixels = np.array([[160.0, 100.0], [480.0, 300.0]])
    np.testing.assert_allclose(normalize(pixels, np.linalg.inv(K_PAPER)), [[0, 0], [1, 1]], atol=1e-12)


def test_a_measurement_flags_what_the_camera_cannot_see():
    """Visible: in front of the camera and inside the image, edges included; a point in the
    camera plane (depth 0) is not visible and is no error."""
    p_WP = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0], [0.0, 0.0, -1.0], [2.0, 0.0, 1.0], [0.1, 0.1, 0.0]])
    X = RigidTransform().GetAsMatrix34()
    x = measure(p_WP, X, K_PAPER, 320.0, 200.0)
    pixels, depths = project(p_WP[:4], RigidTransform(), K_PAPER)
    np.testing.assert_array_equal(x[:8].reshape(4, 2), pixels)
    np.testing.assert_array_equal(x[10:], [1, 1, 0, 0, 0])  # u = 320 is on the edge; behind; outside; plane


def test_normalize_visible_keeps_the_visible_points_in_order():
    pixels = np.array([[160.0, 100.0], [1e9, -1e9], [480.0, 300.0]])
    m = normalize_visible(pixels, np.array([True, False, True]), np.linalg.inv(K_PAPER))
    np.testing.assert_allclose(m, [[0, 0], [1, 1]], atol=1e-12)


def test_border_distance_is_negative_outside():
    d = border_distance(np.array([[160.0, 100.0], [3.0, 100.0], [160.0, 197.0], [-2.0, 50.0]]), 320, 200)
    np.testing.assert_allclose(d, [100, 3, 3, -2])


def test_point_velocity_matches_the_finite_difference_of_projection(rng):
    p_WP = rng.uniform([-0.4, -0.3, 0.8], [0.4, 0.3, 1.5], (6, 3))
    twist = np.array([0.2, -0.1, 0.3, 0.05, -0.02, 0.1])
    dt = 1e-7
    K_inv = np.linalg.inv(K_PAPER)
    m0 = normalize(project(p_WP, RigidTransform(), K_PAPER)[0], K_inv)
    m1 = normalize(project(p_WP, integrate_body_twist(RigidTransform(), twist, dt), K_PAPER)[0], K_inv)
    numeric = (m1 - m0) / dt
    depths = p_WP[:, 2]
    predicted = point_velocity_rotation(m0, twist[:3]) + point_velocity_translation(m0, twist[3:]) / depths[:, None]
    np.testing.assert_allclose(predicted, numeric, atol=1e-5)
    np.testing.assert_allclose(interaction_matrix(m0, depths) @ twist, numeric.ravel(), atol=1e-5)


def test_integrate_body_twist_is_the_se3_exponential(rng):
    from scipy.linalg import expm

    for twist in (rng.normal(size=6), np.array([0, 0, 0, 0.1, 0.2, 0.3]), np.array([1e-8, 0, 0, 0.1, 0, 0])):
        dt = 0.05
        hat = np.zeros((4, 4))
        w, v = twist[:3], twist[3:]
        hat[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
        hat[:3, 3] = v
        X0 = RigidTransform(RotationMatrix(AngleAxis(0.7, [0.0, 0.6, 0.8])), [0.1, -0.2, 0.3])
        expected = X0.GetAsMatrix4() @ expm(dt * hat)
        np.testing.assert_allclose(integrate_body_twist(X0, twist, dt).GetAsMatrix4(), expected, atol=1e-13)


@pytest.mark.parametrize("angle", [0.0, 1e-7, 1e-3, 0.009, 0.011, 0.5, 3.0])
def test_body_twist_is_the_se3_logarithm(rng, angle):
    """body_twist against scipy's matrix logarithm of X_start^-1 X_end, for rotations from
    none to nearly pi (its series below 0.01 rad, its closed form above)."""
    from scipy.linalg import logm

    axis = rng.normal(size=3)
    twist = np.concatenate((angle * axis / np.linalg.norm(axis), rng.normal(size=3)))
    X0 = RigidTransform(RotationMatrix(AngleAxis(0.7, [0.0, 0.6, 0.8])), [0.1, -0.2, 0.3])
    X1 = integrate_body_twist(X0, twist, 1.0)  # turned by `angle` [rad]
    log = np.real(logm(X0.inverse().GetAsMatrix4() @ X1.GetAsMatrix4()))
    expected = np.array([log[2, 1], log[0, 2], log[1, 0], *log[:3, 3]])
    np.testing.assert_allclose(body_twist(X0.GetAsMatrix34(), X1.GetAsMatrix34(), 1.0), expected, atol=1e-9)
    np.testing.assert_allclose(body_twist(X0.GetAsMatrix34(), X1.GetAsMatrix34(), 0.5), 2.0 * expected, atol=2e-9)


def test_holding_a_twist_twice_for_half_the_time_equals_holding_it_once():
    twist = np.array([0.3, -0.2, 0.5, 0.1, 0.0, -0.2])
    X = integrate_body_twist(RigidTransform(), twist, 0.5)
    X_twice = integrate_body_twist(integrate_body_twist(RigidTransform(), twist, 0.25), twist, 0.25)
    np.testing.assert_allclose(X.GetAsMatrix4(), X_twice.GetAsMatrix4(), atol=1e-14)
