"""The rendered camera: the marker detector against the exact projection, points that the
scene really hides, and a closed loop on rendered images."""

import copy
import subprocess
import sys

import numpy as np
import pytest
from conftest import DIAGRAMS, ROOT
from pydrake.systems.framework import DiagramBuilder

from drake_vs.bench import detector_accuracy
from drake_vs.carriers import build_carrier
from drake_vs.core.camera import project, split_measurement
from drake_vs.core.detection import DETECTOR_PIXEL_NOISE, detect_markers, marker_colours
from drake_vs.diagram import add_camera, simulate
from drake_vs.results.summary import summarize
from drake_vs.scenario import load_scenario
from drake_vs.scenario.quantities import image_bands, initial_pose, target_points, true_intrinsics


def _disc(image, centre, radius, rgb, value=1.0):
    rows, columns = np.mgrid[: image.shape[0], : image.shape[1]]
    inside = (columns + 0.5 - centre[0]) ** 2 + (rows + 0.5 - centre[1]) ** 2 <= radius**2
    image[inside, :3] = np.round(255 * value * np.asarray(rgb))


def test_markers_are_told_apart_by_colour_and_located_to_a_fraction_of_a_pixel():
    n = 8
    image = np.zeros((200, 320, 4), np.uint8)
    image[..., :3] = (204, 229, 255)  # Drake's default background
    image[..., 3] = 255
    centres = np.array([[40.3, 50.7], [100.0, 60.2], [160.6, 70.0], [220.1, 80.9], [280.5, 90.4], [60.0, 150.0]])
    for i, centre in enumerate(centres):
        _disc(image, centre, 4.0, marker_colours(n)[i], value=0.5 + 0.1 * i)  # shaded alike
    _disc(image, [318.0, 150.0], 4.0, marker_colours(n)[6])  # cut by the border: leaving the image
    _disc(image, [200.0, 150.0], 6.0, [0.20, 0.35, 0.65])  # a robot's blue: not a marker
    pixels, seen = split_measurement(detect_markers(image, n))
    np.testing.assert_array_equal(seen, [True] * 6 + [False, False])
    np.testing.assert_allclose(pixels[:6], centres, atol=0.25)  # a binary disc of 4 px radius
    assert np.isnan(pixels[6:]).all()


@pytest.fixture(scope="module")
def accuracy():
    return detector_accuracy("example2.yaml", every=60)


def test_the_detector_finds_every_marker_inside_the_image_without_bias(accuracy):
    """On poses of Example 2's run (rendered by Drake), against the exact projection."""
    assert accuracy["frames"] == 50
    assert accuracy["detection_rate"] == 1.0
    assert np.abs(accuracy["bias_px"]).max() < 0.1
    assert np.max(accuracy["std_px"]) < 0.3
    # what the estimator assumes for a rendered camera is the detector's measured error
    assert 0.6 < DETECTOR_PIXEL_NOISE / np.mean(accuracy["std_px"]) < 1.6


def test_a_point_behind_another_really_disappears():
    scenario = load_scenario(DIAGRAMS / "example2_rendered.yaml")
    scenario.target.points.append([1.5 * c for c in scenario.target.points[0]])  # on point 0's ray, farther
    scenario.initial_camera.rotation, scenario.initial_camera.position = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    builder = DiagramBuilder()
    carrier = build_carrier(scenario, period=0.05)
    body = builder.AddSystem(carrier.diagram)
    measurement, _, _ = add_camera(builder, scenario, carrier, body, 0.05)
    builder.ExportOutput(measurement, "measurement")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    body.GetInputPort("twist").FixValue(body.GetMyContextFromRoot(context), np.zeros(6))
    pixels, seen = split_measurement(diagram.GetOutputPort("measurement").Eval(context))
    np.testing.assert_array_equal(seen, [True] * 8 + [False])
    exact = project(target_points(scenario), initial_pose(scenario), true_intrinsics(scenario))[0]
    np.testing.assert_allclose(pixels[:8], exact[:8], atol=0.5)


def test_a_short_closed_loop_on_rendered_images_follows_the_analytic_one(tmp_path):
    out = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, str(ROOT / "diagrams" / "simulate.py"), "example2_rendered", "--duration", "4"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert (out / "figures" / "camera_frames.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rendered = np.load(out / "trajectory.npz")
    analytic_scenario = copy.deepcopy(load_scenario(DIAGRAMS / "example2_rendered.yaml"))
    analytic_scenario.camera.measurement = "analytic"
    analytic_scenario.simulation.duration = 4.0
    analytic = simulate(analytic_scenario)
    # The same servo on the same view, to the detector's error: the same modes at first,
    # and the camera within a millimetre.
    np.testing.assert_array_equal(rendered["state"][:20], analytic.state[:20])
    assert np.abs(rendered["camera_position"] - analytic.camera_position).max() < 1e-3


def test_the_robot_really_hides_a_point():
    """On the PA10-like arm placed as in arm_experiment.yaml, the rendered camera looks back
    at the arm early in Example 2's path: at some ticks its links hide a point that is inside
    the image and in front of the camera, while the others are found; with the points
    left the servo goes on, and every point stays in the image."""
    scenario = load_scenario(DIAGRAMS / "arm_experiment.yaml")
    scenario.camera.measurement = "rendered"
    scenario.camera.pixel_noise = 0.0
    scenario.simulation.duration = 20.0
    run = simulate(scenario)
    distances = image_bands(scenario).distances(run.image_points.reshape(-1, 2)).reshape(run.depth.shape)
    in_view = (run.depth > 0) & (distances > 5.0)
    assert in_view.all()  # every point projects inside the image: a point not found is hidden
    hidden = (run.point_status == 0).sum(axis=1)  # no frame drops, no latency: the frame of the tick
    assert ((1 <= hidden) & (hidden <= 2)).any() and hidden.max() <= 2
    assert summarize(run, scenario)["fov_kept"]


def test_no_shipped_robot_is_painted_in_a_marker_colour():
    """Every colour of the shipped models is less saturated than a marker can be, so that a
    robot in view is never taken for a target point."""
    import colorsys
    import re

    from drake_vs.carriers.robot import MODELS
    from drake_vs.core.detection import SATURATION_MIN

    for urdf in MODELS.glob("*/*.urdf"):
        for rgba in re.findall(r'<color rgba="([^"]+)"', urdf.read_text()):
            r, g, b, _ = map(float, rgba.split())
            assert colorsys.rgb_to_hsv(r, g, b)[1] < SATURATION_MIN, (urdf.name, rgba)
