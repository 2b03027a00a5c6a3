"""The rendered camera's renderer: RenderEngineVtk with camera.render's settings, tried in
a child process before a scene graph is given it.

On some settings VTK does not raise but crashes the process (a segmentation fault, a
smashed stack), and on others it prints errors and goes on with blank images. The
child renders the scenario's markers with the scenario's renderer and camera; what it
could not do is a ScenarioError naming it in one line. Each camera is tried once a
process.

    python -m drake_vs.carriers.renderer < SCENARIO.yaml   (the child: camera and target)
"""

import copy
import os
import signal
import subprocess
import sys
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams, SceneGraph
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import RgbdSensor

from drake_vs.carriers.rendering import marker_instance, markers
from drake_vs.scenario.files import ScenarioError
from drake_vs.scenario.quantities import render_config
from drake_vs.scenario.schema import Scenario

TRIAL_TIMEOUT = 120.0  # s for the child to render one image (its imports included)
_tried: dict[str, str | None] = {}  # the camera and target as YAML -> what went wrong, or None


def check_renderer(scenario: Scenario) -> None:
    """Raises ScenarioError if the scenario's rendered camera cannot render an image."""
    text = yaml_dump_typed(Scenario(camera=scenario.camera, target=scenario.target))
    if text not in _tried:
        _tried[text] = _trial(text)
    if _tried[text] is not None:
        raise ScenarioError(f"camera.render: {_tried[text]}")


def _trial(text: str) -> str | None:
    """What went wrong rendering the scenario of text in a child process, or None."""
    package_root = str(Path(__file__).resolve().parents[2])
    env = os.environ | {"PYTHONPATH": os.pathsep.join(filter(None, [package_root, os.environ.get("PYTHONPATH")]))}
    try:
        result = subprocess.run(
            [sys.executable, "-m", __spec__.name],
            input=text,
            capture_output=True,
            text=True,
            env=env,
            timeout=TRIAL_TIMEOUT,
        )
    except subprocess.TimeoutExpired:
        return f"the renderer did not render an image within {TRIAL_TIMEOUT:g} s"
    if result.returncode < 0:
        return f"the renderer crashed on these settings ({signal.Signals(-result.returncode).name})"
    if result.returncode != 0:
        lines = (result.stdout.strip() or result.stderr.strip() or "failed").splitlines()
        return f"the renderer failed: {lines[-1]}"
    lines = result.stderr.splitlines()
    errors = [i for i, line in enumerate(lines) if line.startswith("ERROR: In ")]
    if errors:
        return f"the renderer reported errors: {' '.join(lines[errors[0] + 1 : errors[0] + 2]).strip()}"
    return None


def add_renderer(scene_graph: SceneGraph, scenario: Scenario) -> None:
    """The rendered camera's renderer (make_renderer) in scene_graph, under camera.render's
    name, unless it has one of that name; its settings tried first (check_renderer)."""
    name = render_config(scenario).renderer_name
    if not scene_graph.HasRenderer(name):
        check_renderer(scenario)
        scene_graph.AddRenderer(name, make_renderer(scenario))


def make_renderer(scenario: Scenario):
    """RenderEngineVtk with camera.render's settings (renderer_class: "", "RenderEngineVtk",
    or Drake's RenderEngineVtkParams) and its background as the clear colour."""
    config = render_config(scenario)
    background = config.background
    given = config.renderer_class
    params = copy.copy(given) if isinstance(given, RenderEngineVtkParams) else RenderEngineVtkParams()
    params.default_clear_color = [background.r(), background.g(), background.b()]
    return MakeRenderEngineVtk(params)


def render_one_image(scenario: Scenario) -> None:
    """Renders the scenario's markers once, as the run's camera would see them from the
    desired pose."""
    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph())
    scene_graph.AddRenderer(render_config(scenario).renderer_name, make_renderer(scenario))
    source = scene_graph.RegisterSource("markers")
    for label, marker in enumerate(markers(scenario), start=1):
        scene_graph.RegisterAnchoredGeometry(source, marker_instance(*marker, label))
    color, depth = render_config(scenario).MakeCameras()
    sensor = builder.AddSystem(RgbdSensor(scene_graph.world_frame_id(), RigidTransform(), color, depth))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    sensor.color_image_output_port().Eval(sensor.GetMyContextFromRoot(context))


def main() -> int:
    scenario = yaml_load_typed(schema=Scenario, data=sys.stdin.read())
    try:
        render_one_image(scenario)
    except Exception as e:  # whatever Drake or VTK raise, as one line for the parent
        print(" ".join(str(e).split()) or type(e).__name__)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
