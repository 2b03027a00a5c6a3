"""Carriers: what moves the servo's camera.

A carrier is a sub-Diagram with one contract, so that the servo's builder connects it
without knowing which one it is:

- input ``twist`` (6): the commanded [omega; v] of the camera frame C, expressed in C
  [rad/s; m/s], held between control ticks;
- output ``X_WC`` (RigidTransform): the camera's true pose in the world W (the desired
  camera frame);
- output ``pose`` (12): the same pose as the rows of [R_WC | p_WC], for Drake's vector
  loggers and the analytic camera;
- output ``achieved_twist`` (6): the twist that moved the camera over the last tick
  (at a tick) or since it (between ticks), from the carrier's own measurement (an arm's
  joint positions through its model), which the servo predicts the points with;
- output ``status`` (1): a CarrierStatus, not OK from the tick at which the carrier
  cannot follow (then it stops); the servo HOLDs, and the run ends;
- optionally ``query_object``, the scene graph's, when the carrier has geometry to draw
  or a rendered camera (the arm always; the free-flying camera when rendered), and the
  vector outputs it names in `Carrier.logged`, logged once per tick for its record.

Adding a carrier (a user's robot, a mobile base) means writing one function
(scenario, *, period) -> Carrier and choosing it in `build_carrier`.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import FrameId
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Diagram

from drake_vs.results.trajectory import ArmRecord
from drake_vs.scenario.schema import DEFAULT_GRAVITY, Scenario


@dataclass(frozen=True)
class Carrier:
    """A built carrier: its sub-Diagram, the outputs to log, and how to make its record.

    record(rows, status): the carrier's part of the results, from the logged rows
    {name: (N, size)} and the final CarrierStatus; None when it adds nothing.
    X_UW: the world as Meshcat shows it upright (+z up).
    camera_mount: for a rendered camera, the scene-graph frame P that carries the camera
    and the camera's pose X_PC in it; None for the analytic camera.
    """

    diagram: Diagram
    logged: tuple[str, ...]
    record: Callable[[dict, int], ArmRecord | None]
    X_UW: RigidTransform
    camera_mount: tuple[FrameId, RigidTransform] | None = None


def upright(gravity_W) -> RigidTransform:
    """X_UW: the world W as Meshcat shows it, +z up (against gravity_W, in W) and +x along
    W's z axis (the desired optical axis) made horizontal."""
    g = np.asarray(gravity_W, dtype=float)
    if not np.linalg.norm(g) > 1e-9:  # no gravity: the default's up
        g = np.asarray(DEFAULT_GRAVITY)
    z = -g / np.linalg.norm(g)
    x = np.array([0.0, 0.0, 1.0]) - z[2] * z
    if np.linalg.norm(x) < 1e-6:  # gravity along the optical axis: W's x made horizontal instead
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x /= np.linalg.norm(x)
    return RigidTransform(RotationMatrix(np.vstack((x, np.cross(z, x), z))))


def build_carrier(scenario: Scenario, *, period: float) -> Carrier:
    """The scenario's carrier, its twist held for `period` [s] (the control period): the
    arm when the scenario has a robot section, else the free-flying camera."""
    if scenario.robot is not None:
        from drake_vs.carriers.arm import arm_carrier

        return arm_carrier(scenario, period=period)
    from drake_vs.carriers.free_flying import free_flying_carrier

    return free_flying_carrier(scenario, period=period)
