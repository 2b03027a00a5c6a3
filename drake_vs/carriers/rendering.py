"""What every carrier gives the scene it draws: the target's markers (the rendered camera's
renderer is drake_vs.carriers.renderer).

A marker is a ball of camera.marker_radius at each target point, in that point's own
colour (core.detection.marker_colours), with the illustration role (Meshcat) and the
perception role (the renderer). The ball is an icosphere of 80 faces (MARKER_MESH), not
Drake's Sphere, which RenderEngineVtk draws as a fine mesh: on software OpenGL eight of
those take about 4 ms a frame more, and the outline of either has the same centre.
"""

from pathlib import Path

import numpy as np
from pydrake.geometry import (
    GeometryInstance,
    MakePhongIllustrationProperties,
    Mesh,
    PerceptionProperties,
    RenderLabel,
    Rgba,
)
from pydrake.math import RigidTransform

from drake_vs.core.detection import marker_colours
from drake_vs.scenario.quantities import target_points
from drake_vs.scenario.schema import Scenario

MARKER_MESH = Path(__file__).parent / "models" / "marker" / "icosphere.obj"  # a unit ball


def markers(scenario: Scenario) -> list[tuple[str, RigidTransform, Mesh, np.ndarray]]:
    """(name, X_WP, shape, RGBA) of each target point's marker."""
    colours = marker_colours(len(target_points(scenario)))
    shape = Mesh(str(MARKER_MESH), scenario.camera.marker_radius)
    return [
        (f"target_point_{i}", RigidTransform(p_WP), shape, np.append(colours[i], 1.0))
        for i, p_WP in enumerate(target_points(scenario))
    ]


def marker_instance(name: str, X_WP: RigidTransform, shape: Mesh, rgba: np.ndarray, label: int) -> GeometryInstance:
    """A marker as a GeometryInstance with both roles, for a scene graph without a plant."""
    instance = GeometryInstance(X_WP, shape, name)
    instance.set_illustration_properties(MakePhongIllustrationProperties(rgba))
    perception = PerceptionProperties()
    perception.AddProperty("phong", "diffuse", Rgba(*rgba))
    perception.AddProperty("label", "id", RenderLabel(label))
    instance.set_perception_properties(perception)
    return instance
