"""Robots described as Drake describes them: model directives, a model to move and its camera
frame; the earlier form of the robot section; a model of one's own; and bad descriptions
(one line, exit 2, nothing written)."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import DIAGRAMS, ROOT

from drake_vs.carriers.robot import MODELS
from drake_vs.diagram import simulate
from drake_vs.scenario import load_scenario
from drake_vs.scenario.schema import PA10_URL

SCRIPT = ROOT / "diagrams" / "simulate.py"
ARM_EXAMPLE1 = (DIAGRAMS / "arm_example1.yaml").read_text()
EARLIER_FORM = ROOT / "tests" / "data" / "arm_example1_earlier_form.yaml"
ROBOT_SECTION = ARM_EXAMPLE1[ARM_EXAMPLE1.index("robot:\n") :]


def _cli(path, out):
    return subprocess.run(
        [sys.executable, str(SCRIPT), str(path), "--out", str(out), "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )


def _with_robot(robot_section: str) -> str:
    return ARM_EXAMPLE1.replace(ROBOT_SECTION, robot_section)


def _add_model(name, url):
    return f"    - add_model:\n        name: {name}\n        file: {url}\n"


def _weld(child, translation="[0.35, 0.5, 0.22]"):
    return (
        f"    - add_weld:\n        parent: world\n        child: {child}\n        X_PC:\n"
        f"          translation: {translation}\n"
        "          rotation: !AngleAxis {angle_deg: 120.0, axis: [1.0, -1.0, 1.0]}\n"
    )


PA10 = _add_model("pa10", PA10_URL) + _weld("pa10::base")
ARM7 = _add_model("arm7", "package://drake_vs_models/arm7/arm7.urdf")
INERTIAL = '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
ONE_JOINT = f"""<?xml version="1.0"?>
<robot name="stick">
  <link name="base">{INERTIAL}</link>
  <link name="tip">{INERTIAL}</link>
  <joint name="J" type="revolute"><parent link="base"/><child link="tip"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="10"/></joint>
</robot>
"""
PACKAGE_XML = '<?xml version="1.0"?>\n<package format="2"><name>{name}</name></package>\n'


def _package(tmp_path, name, files: dict):
    """A package of one's own beside the scenario: tmp_path/name/package.xml and files."""
    root = tmp_path / name
    root.mkdir()
    (root / "package.xml").write_text(PACKAGE_XML.format(name=name))
    for file, text in files.items():
        (root / file).write_text(text)
    return root


BAD_ROBOTS = {
    "missing model file": (
        "robot:\n  directives:\n" + _add_model("pa10", "package://drake_vs_models/pa10/nope.urdf"),
        "nope.urdf",
    ),
    "unknown package": ("robot:\n  directives:\n" + _add_model("x", "package://nowhere/x.urdf"), "nowhere"),
    "unknown frame in a weld": ("robot:\n  directives:\n" + PA10.replace("pa10::base", "pa10::bse"), "bse"),
    "unknown camera frame": ("robot:\n  camera_frame: pa10::lens\n  directives:\n" + PA10, "pa10::lens"),
    "camera frame on another model": (
        "robot:\n  model_instance: pa10\n  camera_frame: arm7::camera\n  directives:\n"
        + PA10
        + ARM7
        + _weld("arm7::base", "[-0.55, 0.5, 0.22]"),
        "not on the model the servo moves",
    ),
    "another model can move": (
        "robot:\n  model_instance: pa10\n  directives:\n" + PA10 + ARM7,
        "'arm7' can move",
    ),
    "several models, none named": (
        "robot:\n  directives:\n" + PA10 + ARM7 + _weld("arm7::base", "[-0.55, 0.5, 0.22]"),
        "robot.model_instance must name",
    ),
    "unknown model instance": ("robot:\n  model_instance: puma\n  directives:\n" + PA10, "'puma'"),
    "no model": ("robot:\n  directives:\n" + _weld("world"), "add no model"),
    "out of reach": (
        "robot:\n  directives:\n" + _add_model("pa10", PA10_URL) + _weld("pa10::base", "[3.0, 0.5, 0.22]"),
        "cannot reach initial_camera",
    ),
    "initial joints of another robot": (
        "robot:\n  initial_joints: [0, 0, 0, 0, 0, 0, 0]\n  directives:\n" + PA10,
        "must have 6 entries (S1 S2 E1 E2 W1 W2)",
    ),
    "earlier form mixed with directives": (
        "robot:\n  base_position: [0.35, 0.5, 0.22]\n  directives:\n" + PA10,
        "earlier form",
    ),
    "bad weld translation": (
        "robot:\n  directives:\n" + PA10.replace("[0.35, 0.5, 0.22]", "[0.35, 0.5]"),
        "robot.directives",
    ),
    "a package that is not there": (
        "robot:\n  packages: [nowhere/package.xml]\n  directives:\n" + PA10,
        "robot.packages: there is no file",
    ),
    "a weld that is not a number": (
        "robot:\n  directives:\n" + PA10.replace("[0.35, 0.5, 0.22]", "[.nan, 0.5, 0.22]"),
        "robot.directives[1].add_weld.X_PC is not a pose of finite numbers",
    ),
    "two directives in one": (
        'robot:\n  directives:\n    - add_model: {name: pa10, file: "' + PA10_URL + '"}\n'
        "      add_frame: {name: pa10::x, X_PF: {base_frame: pa10::flange}}\n" + _weld("pa10::base"),
        "robot.directives[0] must be one directive",
    ),
    "an empty directive": ("robot:\n  directives:\n    - {}\n" + PA10, "robot.directives[0] must be one directive"),
    "a weld that closes a loop": (
        "robot:\n  directives:\n" + PA10 + "    - add_weld: {parent: pa10::camera, child: pa10::turret}\n",
        "robot:",
    ),
    "a plant config Drake refuses": (
        "robot:\n  plant: {time_step: 0.025, contact_model: foo}\n  directives:\n" + PA10,
        "contact_model",
    ),
    "a plant step longer than the control period": (
        "robot:\n  plant: {time_step: 0.1}\n  directives:\n" + PA10,
        "longer than the control period",
    ),
    "earlier form with fields of the new": (
        "robot:\n  base_position: [0, 0, 0]\n  gravity: [9.81, 0, 0]\n",
        "robot.gravity needs robot.directives",
    ),
    "packages as a string": ("robot:\n  packages: nowhere/package.xml\n  directives:\n" + PA10, "robot.packages"),
    "gravity of two entries": ("robot:\n  gravity: [0, 9.81]\n  directives:\n" + PA10, "robot.gravity"),
}


@pytest.mark.parametrize("case", sorted(BAD_ROBOTS))
def test_a_bad_robot_is_one_line_and_exit_2(case, tmp_path):
    robot, expected = BAD_ROBOTS[case]
    path = tmp_path / "bad.yaml"
    path.write_text(_with_robot(robot))
    out = tmp_path / "out"
    result = _cli(path, out)
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert expected in lines[0], lines[0]
    assert not out.exists()


def test_directives_that_include_themselves_are_rejected(tmp_path):
    _package(
        tmp_path, "loops", {"loop.dmd.yaml": "directives:\n- add_directives: {file: package://loops/loop.dmd.yaml}\n"}
    )
    robot = "robot:\n  packages: [loops/package.xml]\n  directives:\n" + PA10
    robot += "    - add_directives: {file: package://loops/loop.dmd.yaml}\n"
    (tmp_path / "bad.yaml").write_text(_with_robot(robot))
    result = _cli(tmp_path / "bad.yaml", tmp_path / "out")
    assert result.returncode == 2 and "includes itself" in result.stderr, result.stderr


def test_actuators_in_another_order_than_the_joints_are_rejected(tmp_path):
    urdf = (MODELS / "pa10" / "pa10.urdf").read_text()
    head, transmissions = urdf.split("  <transmission", 1)
    blocks = ["  <transmission" + b for b in transmissions.removesuffix("</robot>\n").split("  <transmission")]
    _package(tmp_path, "mine", {"arm.urdf": head + "".join(reversed(blocks)) + "</robot>\n"})
    robot = "robot:\n  packages: [mine/package.xml]\n  directives:\n"
    robot += _add_model("arm", "package://mine/arm.urdf") + _weld("arm::base")
    (tmp_path / "bad.yaml").write_text(_with_robot(robot))
    result = _cli(tmp_path / "bad.yaml", tmp_path / "out")
    assert result.returncode == 2 and "another order than its joints" in result.stderr, result.stderr


def test_a_robot_whose_dynamics_drake_refuses_is_one_line(tmp_path):
    """A massless last link makes the mass matrix singular: the run stops with one line."""
    urdf = (MODELS / "arm7" / "arm7.urdf").read_text()
    for link in ("flange", "camera"):
        start = urdf.index(f'<link name="{link}">')
        inertial = urdf.index("<inertial>", start)
        urdf = urdf[:inertial] + urdf[urdf.index("</inertial>", inertial) + len("</inertial>") :]
    _package(tmp_path, "light", {"arm7.urdf": urdf})
    text = (DIAGRAMS / "arm7_example2.yaml").read_text()
    text = text.replace("package://drake_vs_models/arm7/arm7.urdf", "package://light/arm7.urdf")
    text = text.replace("robot:\n", "robot:\n  packages: [light/package.xml]\n")
    (tmp_path / "bad.yaml").write_text(text)
    result = _cli(tmp_path / "bad.yaml", tmp_path / "out")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "Traceback" not in result.stderr


def test_a_package_xml_that_is_not_one_is_rejected(tmp_path):
    (tmp_path / "bad.xml").write_text("<not a package")
    robot = "robot:\n  packages: [bad.xml]\n  directives:\n" + PA10
    (tmp_path / "bad.yaml").write_text(_with_robot(robot))
    result = _cli(tmp_path / "bad.yaml", tmp_path / "out")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "robot.packages" in result.stderr and "Traceback" not in result.stderr


def test_a_model_without_actuators_or_joints_is_rejected(tmp_path):
    rock = ONE_JOINT.replace('type="revolute"', 'type="fixed"')
    _package(tmp_path, "my_models", {"stick.urdf": ONE_JOINT, "rock.urdf": rock})
    for model, expected in (("stick", "0 of its 1 joints are actuated"), ("rock", "has no joints to move")):
        robot = "robot:\n  packages: [my_models/package.xml]\n  camera_frame: tip\n  directives:\n"
        robot += _add_model(model, f"package://my_models/{model}.urdf") + _weld(f"{model}::base")
        (tmp_path / "bad.yaml").write_text(_with_robot(robot))
        result = _cli(tmp_path / "bad.yaml", tmp_path / "out")
        assert result.returncode == 2 and expected in result.stderr, result.stderr


def test_a_robot_of_ones_own_from_a_package_beside_the_scenario(tmp_path):
    """package.xml paths are relative to the scenario file; the model is then any URDF or
    SDFormat file there (here a copy of the shipped arm under another name), and add_frame
    can mount the camera on any of its frames (here where the shipped arm has it)."""
    urdf = (MODELS / "pa10" / "pa10.urdf").read_text().replace('<robot name="pa10">', '<robot name="my_arm">')
    (tmp_path / "models").mkdir()
    _package(tmp_path / "models", "my_robots", {"arm.urdf": urdf})
    robot = "robot:\n  packages: [models/my_robots/package.xml]\n  camera_frame: mine::lens\n  directives:\n"
    robot += _add_model("mine", "package://my_robots/arm.urdf") + _weld("mine::base")
    robot += "    - add_frame:\n        name: mine::lens\n"
    robot += "        X_PF: {base_frame: mine::flange, translation: [0.0, 0.0, 0.05]}\n"
    (tmp_path / "mine.yaml").write_text(_with_robot(robot))
    scenario = load_scenario(tmp_path / "mine.yaml")
    scenario.simulation.duration = 3.0
    mine = simulate(scenario)
    shipped = load_scenario(DIAGRAMS / "arm_example1.yaml")
    shipped.simulation.duration = 3.0
    np.testing.assert_allclose(mine.arm.q, simulate(shipped).arm.q, atol=1e-9)


def test_the_earlier_form_of_the_robot_section_is_the_pa10_welded_at_its_base():
    """Files with robot.base_position and base_rotation (and no directives) still load: as
    the directives that add the PA10-like arm and weld its base there, with gravity along
    the base's -z. They run as the same file in the new form."""
    earlier = load_scenario(EARLIER_FORM)
    assert "base_position" in EARLIER_FORM.read_text() and "directives" not in EARLIER_FORM.read_text()
    robot = earlier.robot
    assert robot.base_position is None and robot.base_rotation is None
    assert [d.add_model.file for d in robot.directives if d.add_model] == [PA10_URL]
    weld = next(d.add_weld for d in robot.directives if d.add_weld)
    assert (weld.parent, weld.child) == ("world", "pa10::base")
    np.testing.assert_allclose(weld.X_PC.translation, [0.35, 0.5, 0.22])
    np.testing.assert_allclose(robot.gravity, [0.0, 9.81, 0.0], atol=1e-12)
    now = load_scenario(DIAGRAMS / "arm_example1.yaml")
    for scenario in (earlier, now):
        scenario.simulation.duration = 5.0
    a, b = simulate(earlier), simulate(now)
    np.testing.assert_array_equal(a.state, b.state)
    # The two welds' rotations differ in their last bits (exponential coordinates against
    # an angle in degrees), and the IK that finds the start converges to its own tolerance
    # (1e-6 of orientation): the starts, and so the runs, agree to that (1.5e-6 rad measured).
    np.testing.assert_allclose(a.arm.q, b.arm.q, atol=1e-5)
    np.testing.assert_allclose(a.camera_position, b.camera_position, atol=1e-5)


def test_an_earlier_robot_section_that_is_empty_is_the_pa10_at_the_origin(tmp_path):
    text = EARLIER_FORM.read_text()
    (tmp_path / "x.yaml").write_text(text[: text.index("robot:\n")] + "robot: {}\n")
    robot = load_scenario(tmp_path / "x.yaml").robot
    weld = next(d.add_weld for d in robot.directives if d.add_weld)
    np.testing.assert_array_equal(weld.X_PC.translation, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(robot.gravity, [0.0, 0.0, -9.81])
