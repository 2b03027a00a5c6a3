"""Shared fixtures: the paper's camera and random, non-degenerate two-view cases; a
command stopped by a signal."""

import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_vs.core.camera import normalize, project
from drake_vs.scenario.quantities import initial_pose, target_points

ROOT = Path(__file__).resolve().parent.parent
DIAGRAMS = ROOT / "diagrams"
K_PAPER = np.array([[320.0, 0.0, 160.0], [0.0, 200.0, 100.0], [0.0, 0.0, 1.0]])


def stopped_run(script: Path, *args, signum, after: float) -> tuple[int, str]:
    """(exit status, stderr) of `python script args` sent signum after `after` seconds."""
    process = subprocess.Popen(
        [sys.executable, str(script), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    time.sleep(after)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    return process.returncode, stderr


def carrier_with_constant_twist(carrier, twist):
    """A carrier driven by a constant twist: (simulator, the carrier, its context)."""
    builder = DiagramBuilder()
    body = builder.AddSystem(carrier.diagram)
    source = builder.AddSystem(ConstantVectorSource(np.asarray(twist, float)))
    builder.Connect(source.get_output_port(), body.GetInputPort("twist"))
    simulator = Simulator(builder.Build())
    return simulator, body, body.GetMyContextFromRoot(simulator.get_context())


def joint_limit_start(scenario) -> list:
    """Joints placing the arm of arm_example2.yaml at its initial_camera on the branch whose
    last joint is past +2 rad, turned a full turn back (the same camera pose, 0.8 rad from
    the lower limit): the servo's rotation then drives that joint into its limit."""
    from drake_vs.carriers.arm import ik_solutions, make_arm_plant

    plant, _, robot = make_arm_plant(scenario)
    q = next(q for q in ik_solutions(plant, robot, initial_pose(scenario), scenario.simulation.seed) if q[5] > 2.0)
    q[5] -= 2 * np.pi
    return q.tolist()


@dataclass
class TwoViews:
    """Points seen from the desired camera (X_WC = identity) and from X_WC."""

    p_WP: np.ndarray
    X_WC: RigidTransform
    pixels: np.ndarray
    desired_pixels: np.ndarray

    @property
    def m(self):
        return normalize(self.pixels, np.linalg.inv(K_PAPER))

    @property
    def m_desired(self):
        return normalize(self.desired_pixels, np.linalg.inv(K_PAPER))

    @property
    def r(self):
        """Axis-angle of R_CW."""
        aa = self.X_WC.rotation().inverse().ToAngleAxis()
        return aa.angle() * aa.axis()

    @property
    def t_dir(self):
        t = self.X_WC.inverse().translation()
        return t / np.linalg.norm(t)


def random_two_views(rng, n=8, max_angle=2.5) -> TwoViews:
    """A random pose and n random points in front of both cameras."""
    while True:
        p_WP = rng.uniform([-0.4, -0.4, 0.8], [0.4, 0.4, 1.6], (n, 3))
        axis = rng.normal(size=3)
        R_WC = RotationMatrix(AngleAxis(rng.uniform(0.05, max_angle), axis / np.linalg.norm(axis)))
        X_WC = RigidTransform(R_WC, rng.uniform(-0.4, 0.4, 3))
        pixels, depths = project(p_WP, X_WC, K_PAPER)
        if np.all(depths > 0.1) and np.linalg.norm(X_WC.translation()) > 0.05:
            return TwoViews(p_WP, X_WC, pixels, project(p_WP, RigidTransform(), K_PAPER)[0])


@pytest.fixture
def rng():
    return np.random.default_rng(20040601)


@pytest.fixture
def example2_points():
    """The 8 target points of the shipped examples, p_WP (8, 3) [m]."""
    from drake_vs.scenario import load_scenario

    return target_points(load_scenario(DIAGRAMS / "example2.yaml"))


from browser import chromium_fixture  # noqa: E402, F401  (the `chromium` fixture, for every test module)
