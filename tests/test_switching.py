import numpy as np
import pytest
from conftest import K_PAPER

from drake_vs.core.camera import normalize
from drake_vs.core.switching import (
    Gains,
    ImageBands,
    Mode,
    ibvs_twist,
    moves_inward,
    point_zones,
    pose_twist,
    switching_mode,
)

BANDS = ImageBands(width=320, height=200, inner=5, outer=5)
K_INV = np.linalg.inv(K_PAPER)
GAINS = Gains(rotation=0.5, translation=0.2, backward=0.3, image=0.4)
# Seven points well inside A0 and one more, placed by each test.
INTERIOR = np.array([[100, 60], [220, 60], [160, 100], [100, 140], [220, 140], [130, 90], [190, 110]], float)


def _mode(extra_pixel, r, t_dir=(0.0, 0.0, 1.0)):
    pixels = np.vstack((INTERIOR, extra_pixel))
    zones = point_zones(BANDS.distances(pixels), np.zeros(8, int), BANDS, hysteresis=0.0)
    m = normalize(pixels, K_INV)
    return switching_mode(pixels, m, zones, np.asarray(r, float), np.asarray(t_dir, float), BANDS, K_PAPER, 0.1)


def test_s1_when_every_point_is_in_a0():
    assert _mode([160, 50], r=[0.0, 1.0, 0.0]) == Mode.S1


def test_s1_when_a_point_is_in_a1_but_the_rotation_is_small():
    assert _mode([7, 100], r=[0.0, 0.05, 0.0]) == Mode.S1


def test_s2r_when_rotation_pushes_the_a1_point_inward():
    # At the left border (u = 7 px, in A1), omega_y < 0 moves points right: x' = -(1 + x^2) omega_y.
    assert _mode([7, 100], r=[0.0, -0.5, 0.0]) == Mode.S2R


def test_s2t_when_only_translation_pushes_the_a1_point_inward():
    # Rotation pushes it out (omega_y > 0); moving left (v_x < 0) moves points right.
    assert _mode([7, 100], r=[0.0, 0.5, 0.0], t_dir=[-1.0, 0.0, 0.0]) == Mode.S2T


def test_s3_when_neither_law_pushes_the_a1_point_inward():
    assert _mode([7, 100], r=[0.0, 0.5, 0.0], t_dir=[1.0, 0.0, 0.0]) == Mode.S3


def test_s3_when_a_point_is_in_the_outer_band():
    assert _mode([3, 100], r=[0.0, -0.5, 0.0]) == Mode.S3
    assert _mode([160, 198], r=[0.0, 0.05, 0.0]) == Mode.S3


def test_a_corner_point_must_move_away_from_both_sides():
    corner = np.array([[7.0, 7.0]])
    assert moves_inward(corner, np.array([[1.0, 1.0]]), BANDS, 10.0)
    assert not moves_inward(corner, np.array([[1.0, -1.0]]), BANDS, 10.0)
    assert not moves_inward(corner, np.array([[1.0, 0.0]]), BANDS, 10.0)  # tangent is not inward
    assert moves_inward(np.array([[313.0, 100.0]]), np.array([[-1.0, 5.0]]), BANDS, 10.0)


@pytest.mark.parametrize("hysteresis", [0.0, 2.0])
def test_points_enter_a_band_at_its_edge_and_leave_it_past_the_hysteresis(hysteresis):
    edge_a0, edge_a2 = BANDS.inner + BANDS.outer, BANDS.outer

    def zone(margin, previous):
        return int(point_zones(np.array([margin]), np.array([previous]), BANDS, hysteresis)[0])

    # Entering is never delayed, whatever the previous zone.
    assert zone(edge_a0 - 0.01, 0) == 1
    assert zone(edge_a2 - 0.01, 0) == 2
    assert zone(edge_a2 - 0.01, 1) == 2
    # Leaving A2 for A1, and A1 for A0, needs the hysteresis past the edge.
    assert zone(edge_a2 + 0.5 * hysteresis + 0.01, 2) == (2 if hysteresis else 1)
    assert zone(edge_a2 + hysteresis + 0.01, 2) == 1
    assert zone(edge_a0 + 0.5 * hysteresis + 0.01, 1) == (1 if hysteresis else 0)
    assert zone(edge_a0 + hysteresis + 0.01, 1) == 0
    assert zone(edge_a0 + hysteresis + 0.01, 2) == 0  # from A2 straight to A0, both edges cleared


@pytest.mark.parametrize(
    "pixel, r, t_dir, mode, expected",
    [
        ([160, 50], [0.0, 1.0, 0.0], [0.0, 0.6, 0.8], Mode.S1, [0, 0.5, 0, 0, 0.024, 0.032]),  # law (1)
        ([7, 100], [0.0, -0.5, 0.0], [0.0, 0.6, 0.8], Mode.S2R, [0, -0.25, 0, 0, 0, 0]),  # law (3)
        ([7, 100], [0.0, 0.5, 0.0], [-1.0, 0.0, 0.0], Mode.S2T, [0, 0, 0, -0.04, 0, 0]),  # law (4)
        ([3, 100], [0.0, 0.5, 0.0], [1.0, 0.0, 0.0], Mode.S3, [0, 0, 0, 0, 0, -0.06]),  # law (5)
    ],
)
def test_each_state_commands_its_law(pixel, r, t_dir, mode, expected):
    assert _mode(pixel, r, t_dir) == mode
    np.testing.assert_allclose(
        pose_twist(mode, np.asarray(r, float), np.asarray(t_dir, float), 1.0, 0.2, GAINS), expected, atol=1e-12
    )


def test_the_translation_speed_vanishes_with_the_parallax_while_rotation_remains():
    """v = lambda_t min(eps, parallax) t/|t|: the paper's speed far from the goal, and one
    that goes to zero with t (the parallax) even when the image error, dominated by the
    remaining rotation, does not."""
    error = 0.3
    far = pose_twist(Mode.S1, np.array([0.0, 0.8, 0.0]), np.array([1.0, 0.0, 0.0]), 0.9, error, GAINS)
    np.testing.assert_allclose(far[3:], [GAINS.translation * error, 0, 0])
    for parallax in (1e-2, 1e-4, 0.0):
        twist = pose_twist(Mode.S1, np.array([0.0, 0.8, 0.0]), np.array([1.0, 0.0, 0.0]), parallax, error, GAINS)
        np.testing.assert_allclose(twist[3:], [GAINS.translation * parallax, 0, 0])
        np.testing.assert_allclose(twist[:3], [0, 0.4, 0])  # the rotation goes on


def test_ibvs_recovers_a_pure_translation_to_first_order():
    # At depth 1, v_x moves every point by -v_x (x' = -v_x / Z): an image error of +e in
    # x is corrected by v_x = +gain e, with no other translation.
    m_desired = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2], [0.0, 0.1]])
    m = m_desired + [0.01, 0.0]
    twist = ibvs_twist(m, m_desired, np.ones(5), gain=1.0)
    assert twist[3] == pytest.approx(0.01, rel=0.05)
    assert np.abs(twist[[4, 5]]).max() < 1e-3


def test_the_blend_takes_back_at_most_its_share_of_the_inward_motion_and_of_the_room():
    """A point 7 px from the left side (in A1: no room beyond A0's edge at 10 px): its own
    motion 2 px/tick inward, the other -3 px/tick (outward): the other may join at
    0.5 * 2 / 3 of itself. Farther in, the room beyond the edge lets in more, a fifth of
    it a tick, smoothly; a second motion that moves it inward bounds nothing, and deep
    inside a side (90 px of room from top and bottom) a large motion toward it is free."""
    from drake_vs.core.switching import blend_fraction

    pixels, own = np.array([[7.0, 100.0]]), np.array([[2.0, 0.0]])
    assert blend_fraction(pixels, own, np.array([[-3.0, 0.0]]), BANDS, 0.5, 0.2) == pytest.approx(1.0 / 3.0)
    assert blend_fraction(pixels, own, np.array([[3.0, 5.0]]), BANDS, 0.5, 0.2) == 1.0
    assert blend_fraction(pixels, own, np.array([[0.0, -9.0]]), BANDS, 0.5, 0.2) == 1.0
    room = blend_fraction(np.array([[15.0, 100.0]]), own, np.array([[-3.0, 0.0]]), BANDS, 0.5, 0.2)
    assert room == pytest.approx((0.5 * 2.0 + 0.2 * 5.0) / 3.0)
    nearer = blend_fraction(np.array([[14.0, 100.0]]), own, np.array([[-3.0, 0.0]]), BANDS, 0.5, 0.2)
    assert nearer < room and nearer == pytest.approx((1.0 + 0.2 * 4.0) / 3.0)  # no jump at any distance
    # At a corner, both sides count: the smaller fraction.
    corner, own2 = np.array([[7.0, 7.0]]), np.array([[2.0, 4.0]])
    assert blend_fraction(corner, own2, np.array([[-1.0, -8.0]]), BANDS, 0.5, 0.2) == pytest.approx(0.25)
