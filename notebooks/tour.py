# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A tour of the diagram
#
# How drake_vs builds the switching visual servo out of Drake systems, how to step it, how
# a gain or a band changes what happens, and the eye-in-hand arm in Meshcat.

# %%
import dataclasses
import os

import matplotlib.pyplot as plt
import networkx as nx
import numpy as np
from pydrake.geometry import StartMeshcat
from pydrake.systems.analysis import Simulator

from drake_vs.core.switching import Mode
from drake_vs.diagram import build_diagram, simulate
from drake_vs.results.figures import draw_camera_view, draw_velocities
from drake_vs.results.summary import format_summary, summarize
from drake_vs.scenario import load_scenario
from drake_vs.scenario.shipped import shipped_files

DIAGRAMS = shipped_files()  # the scenario files in diagrams/
# The test suite sets DRAKE_VS_QUICK=1 to run a shortened version.
QUICK = os.environ.get("DRAKE_VS_QUICK") == "1"

# %% [markdown]
# ## The systems and their ports
#
# A scenario file becomes a Diagram: the carrier (here the free-flying camera; an arm is a
# carrier with the same ports: `twist` in, `X_WC` and `status` out), the projection of the
# target points, the pose estimator (essential matrix, warm-started from its last fit) and
# the switching controller. Both update every 50 ms, each calling one half of the servo
# core's tick (`drake_vs.core.servo`). Loggers record one row per control tick.

# %%
scenario = load_scenario(DIAGRAMS / "example2.yaml")
servo = build_diagram(scenario)
diagram = servo.diagram
for system in diagram.GetSystems():
    inputs = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    outputs = [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]
    print(f"{system.get_name():16s} in: {', '.join(inputs) or '-':45s} out: {', '.join(outputs)}")

# %%
# The graph of connections, drawn from the diagram itself: an arrow per connected pair of
# systems, labelled with the output ports it carries.
ports = {}
for (to_system, _), (from_system, from_port) in diagram.connection_map().items():
    edge = (from_system.get_name(), to_system.get_name())
    ports.setdefault(edge, set()).add(from_system.get_output_port(from_port).get_name())
graph = nx.DiGraph(list(ports))
fig, ax = plt.subplots(figsize=(11, 6))
layout = nx.spring_layout(graph, seed=3, k=1.2)
nx.draw_networkx(graph, layout, ax=ax, node_color="#cfe2ff", node_size=2600, font_size=8, arrowsize=15)
nx.draw_networkx_edge_labels(
    graph, layout, edge_labels={edge: ", ".join(sorted(names)) for edge, names in ports.items()}, font_size=7, ax=ax
)
ax.set_axis_off()

# %% [markdown]
# ## Stepping a simulation
#
# The Simulator can be advanced tick by tick; the controller's command (its twist and
# mode, exported by the Diagram) is a state output, held between ticks.

# %%
simulator = Simulator(diagram)
context = simulator.get_context()
for t in np.arange(0.0, 2.0, 0.25):
    simulator.AdvanceTo(t)
    mode = Mode(int(diagram.GetOutputPort("mode").Eval(context)[0]))
    twist = diagram.GetOutputPort("twist").Eval(context)
    p_WC = diagram.GetOutputPort("X_WC").Eval(context).translation()
    print(f"t = {t:4.2f} s  {mode.name:4s}  |ω| = {np.linalg.norm(twist[:3]):.3f} rad/s  p_WC = {np.round(p_WC, 3)}")

# %% [markdown]
# ## Changing a gain, the bands or the hysteresis
#
# Assumption 1 of the paper asks the outer band to be at least the largest image shift per
# tick. Doubling the rotation gain breaks it; widening the bands makes the switching start
# earlier and keeps the points further from the border; without the band hysteresis and
# the dwell, the law switches at almost every other tick while points slide along a band.

# %%
duration = 30.0 if QUICK else scenario.simulation.duration
variants = {
    "as shipped": scenario,
    "rotation gain x2": dataclasses.replace(
        scenario,
        controller=dataclasses.replace(
            scenario.controller, gains=dataclasses.replace(scenario.controller.gains, rotation=0.2)
        ),
    ),
    "bands 10 px": dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, inner_band=10.0, outer_band=10.0)
    ),
    "no hysteresis, no dwell": dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, hysteresis=0.0, dwell=0.0)
    ),
}
fig, axes = plt.subplots(2, 2, figsize=(13, 7.5))
for ax, (label, variant) in zip(axes.ravel(), variants.items(), strict=True):
    variant = dataclasses.replace(variant, simulation=dataclasses.replace(variant.simulation, duration=duration))
    trajectory = simulate(variant)
    summary = summarize(trajectory, variant)
    draw_camera_view(ax, trajectory, variant)
    ax.set_title(
        f"{label}: closest {summary['min_margin_px']:.1f} px, shift {summary['max_tick_shift_px']:.1f} px/tick, "
        f"{summary['switches']} switches",
        fontsize="small",
    )
    print(f"--- {label}\n{format_summary(summary)}")
fig.tight_layout()

# %% [markdown]
# ## A real camera: latency, lost frames and wrong matches
#
# `camera.latency`, `camera.frame_drop` and `camera.outliers` put a real camera's chain
# between the image and the controller. The controller brings each frame forward by the
# latency it assumes (`controller.latency`, by default the camera's), with the twists it
# commanded since the exposure; told no latency, the same servo acts on where the points
# were 150 ms ago. Wrong matches are gated against their predictions and left out of the
# estimate; lost frames are carried over from the prediction.


# %%
def with_chain(base, latency=0.0, assumed=None, frame_drop=0.0, outliers=0.0, noise=0.0):
    """The scenario with a camera chain, the controller assuming `assumed` [s] of latency
    (None: the camera's)."""
    camera = dataclasses.replace(
        base.camera, latency=latency, frame_drop=frame_drop, outliers=outliers, pixel_noise=noise
    )
    controller = dataclasses.replace(base.controller, latency=assumed)
    simulation = dataclasses.replace(base.simulation, duration=duration)
    return dataclasses.replace(base, camera=camera, controller=controller, simulation=simulation)


chains = {
    "150 ms, compensated": with_chain(scenario, latency=0.15),
    "150 ms, not compensated": with_chain(scenario, latency=0.15, assumed=0.0),
    "5 % wrong matches, 0.25 px": with_chain(scenario, outliers=0.05, noise=0.25),
    "30 % of frames lost": with_chain(scenario, frame_drop=0.3),
}
fig, axes = plt.subplots(2, 2, figsize=(13, 7.5))
for ax, (label, variant) in zip(axes.ravel(), chains.items(), strict=True):
    trajectory = simulate(variant)
    summary = summarize(trajectory, variant)
    draw_camera_view(ax, trajectory, variant)
    kept = "every point kept" if summary["fov_kept"] else "a point LOST"
    ax.set_title(
        f"{label}: {kept}, {summary['wrong_matches_accepted']} of {summary['wrong_matches']} wrong matches "
        f"taken, {summary['frames_dropped']} frames lost",
        fontsize="small",
    )
    print(f"--- {label}\n{format_summary(summary)}")
fig.tight_layout()

# %% [markdown]
# ## The eye-in-hand arm in Meshcat
#
# The same systems on a PA10-like arm: a MultibodyPlant with PD-controlled joints and
# gravity compensation, Drake's differential IK from the camera twist to the joints. Open
# the printed URL to watch; the frustum shows the camera's image with its bands, the
# desired points (green) and the measured ones (orange).

# %%
meshcat = StartMeshcat()
arm = load_scenario(DIAGRAMS / "arm_example1.yaml")
if QUICK:
    arm.simulation.duration = 3.0
trajectory = simulate(arm, meshcat=meshcat, realtime_rate=0.0 if QUICK else 4.0)
summary = summarize(trajectory, arm)
print(format_summary(summary))
fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 4))
draw_velocities(axes, trajectory)
