import numpy as np
import pytest
from conftest import K_PAPER

from drake_vs.camera import normalize
from drake_vs.estimation import EstimateStatus, RelativePose
from drake_vs.switching import ControlLaw, Gains, ImageBands, Mode, control, ibvs_twist, moves_inward, switching_mode

BANDS = ImageBands(width=320, height=200, inner=5, outer=5)
K_INV = np.linalg.inv(K_PAPER)
GAINS = Gains(rotation=0.5, translation=0.2, backward=0.3, image=0.4)
# Seven points well inside A0 and one more, placed by each test.
INTERIOR = np.array([[100, 60], [220, 60], [160, 100], [100, 140], [220, 140], [130, 90], [190, 110]], float)


def _mode(extra_pixel, r, t_dir=(0.0, 0.0, 1.0)):
    pixels = np.vstack((INTERIOR, extra_pixel))
    pose = RelativePose(EstimateStatus.OK, np.asarray(r, float), np.asarray(t_dir, float))
    return switching_mode(pixels, normalize(pixels, K_INV), pose, BANDS, K_PAPER, rotation_threshold=0.1)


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
    assert moves_inward(corner, np.array([[1.0, 1.0]]), BANDS)
    assert not moves_inward(corner, np.array([[1.0, -1.0]]), BANDS)
    assert not moves_inward(corner, np.array([[1.0, 0.0]]), BANDS)  # tangent is not inward
    assert moves_inward(np.array([[313.0, 100.0]]), np.array([[-1.0, 5.0]]), BANDS)


def _law(name="switching"):
    m_desired = normalize(np.vstack((INTERIOR, [[150.0, 80.0]])), K_INV)  # only IBVS reads it
    return ControlLaw(name, BANDS, K_PAPER, GAINS, 0.1, 1e-3, m_desired, np.ones(8))


def _control(law, extra_pixel, r, t_dir, error=0.2, status=EstimateStatus.OK, visible=None):
    pixels = np.vstack((INTERIOR, extra_pixel))
    pose = RelativePose(status, np.asarray(r, float), np.asarray(t_dir, float))
    visible = np.ones(8, bool) if visible is None else visible
    return control(law, pixels, normalize(pixels, K_INV), visible, pose, error)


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
    got_mode, twist = _control(_law(), pixel, r, t_dir, error=0.2)
    assert got_mode == mode
    np.testing.assert_allclose(twist, expected, atol=1e-12)


def test_pbvs_applies_law_1_even_near_the_border():
    mode, twist = _control(_law("pbvs"), [3, 100], [0.0, 0.5, 0.0], [1.0, 0.0, 0.0], error=0.2)
    assert mode == Mode.S1
    np.testing.assert_allclose(twist, [0, 0.25, 0, 0.04, 0, 0])


def test_converged_below_the_stop_error_and_hold_without_an_estimate():
    assert _control(_law(), [160, 50], [0, 1.0, 0], [0, 0, 1.0], error=5e-4)[0] == Mode.CONVERGED
    for status in (EstimateStatus.DEGENERATE, EstimateStatus.TOO_FEW_POINTS):
        mode, twist = _control(_law(), [160, 50], [0, 1.0, 0], [0, 0, 1.0], status=status)
        assert mode == Mode.HOLD
        np.testing.assert_array_equal(twist, np.zeros(6))


def test_a_missing_point_counts_as_outside_the_image():
    visible = np.array([True] * 7 + [False])
    assert _control(_law(), [160, 50], [0, 1.0, 0], [0, 0, 1.0], visible=visible)[0] == Mode.S3


def test_ibvs_recovers_a_pure_translation_to_first_order():
    # At depth 1, v_x moves every point by -v_x (x' = -v_x / Z): an image error of +e in
    # x is corrected by v_x = +gain e, with no other translation.
    m_desired = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2], [0.0, 0.1]])
    m = m_desired + [0.01, 0.0]
    twist = ibvs_twist(m, m_desired, np.ones(5), gain=1.0)
    assert twist[3] == pytest.approx(0.01, rel=0.05)
    assert np.abs(twist[[4, 5]]).max() < 1e-3
