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
# # The paper reproduced
#
# G. Chesi, K. Hashimoto, D. Prattichizzo and A. Vicino, *"Keeping Features in the Field
# of View in Eye-In-Hand Visual Servoing: A Switching Approach"*, IEEE T-RO 20(5), 2004,
# Section IV-A: Example 1 (Fig. 2), Example 2 (Fig. 3 b-e) and Example 2 with wrong
# intrinsics (Fig. 3 f-i), each next to the PBVS and IBVS baselines from the same start.
#
# The scenarios are the shipped `diagrams/example1.yaml`, `example2.yaml` and
# `example2_khat.yaml`. The paper lists neither its 8 points nor its gains; the files
# say which were chosen and why.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

from drake_vs.core import laws
from drake_vs.core.rotation import rotation_angles
from drake_vs.diagram import simulate
from drake_vs.results.figures import (
    draw_camera_view,
    draw_errors,
    draw_law_comparison,
    draw_path_3d,
    draw_state_timeline,
    draw_velocities,
)
from drake_vs.results.summary import summarize
from drake_vs.scenario import load_scenario
from drake_vs.scenario.shipped import shipped_files

DIAGRAMS = shipped_files()  # the scenario files in diagrams/
# The test suite sets DRAKE_VS_QUICK=1 to run a shortened version (30 s per simulation).
QUICK = os.environ.get("DRAKE_VS_QUICK") == "1"
LAWS = ("switching", "pbvs", "ibvs")


def run(name, law):
    scenario = load_scenario(DIAGRAMS / name)
    scenario.controller.law = law
    if QUICK:
        scenario.simulation.duration = 30.0
    trajectory = simulate(scenario)
    return scenario, trajectory, summarize(trajectory, scenario)


runs = {
    (name, law): run(name, law) for name in ("example1.yaml", "example2.yaml", "example2_khat.yaml") for law in LAWS
}


# %%
def show_example(name):
    """The panels of Figs. 2 and 3 for the switching law, then the camera views of all three laws."""
    scenario, trajectory, summary = runs[(name, "switching")]
    fig = plt.figure(figsize=(13, 8))
    grid = fig.add_gridspec(3, 2)
    draw_velocities([fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])], trajectory)
    draw_state_timeline(fig.add_subplot(grid[2, 0]), trajectory)
    draw_camera_view(fig.add_subplot(grid[0:2, 1]), trajectory, scenario)
    draw_path_3d(fig.add_subplot(grid[2, 1], projection="3d"), trajectory, scenario)
    fig.suptitle(f"{name}: switching law")
    fig.tight_layout()
    fig, axes = plt.subplots(1, 3, figsize=(15, 3.6))
    for ax, law in zip(axes, LAWS, strict=True):
        scenario, trajectory, summary = runs[(name, law)]
        draw_camera_view(ax, trajectory, scenario)
        kept = "all points kept" if summary["fov_kept"] else "a point LOST"
        ax.set_title(f"{law}: {kept}, {'converged' if summary['converged'] else 'not converged'}")
    fig.tight_layout()


# %% [markdown]
# ## Example 1 (Fig. 2)
#
# θ = [π/12, π/6, −π/8] rad, c = [−100, 24, −10] cm. The paper: the camera centre follows
# a straight line, the backward motion (S3) is never used, and the state switches among
# S1, S2R and S2T while points touch the inner band (its interval F).

# %%
show_example("example1.yaml")

# %% [markdown]
# ## Example 2 (Fig. 3 b-e)
#
# θ = [π/10, 4π/5, π/10] rad, c = [−60, −10, 150] cm, a rotation of about 146°. The paper:
# the backward motion is needed, and every point stays in view.

# %%
show_example("example2.yaml")

# %% [markdown]
# ## Example 2 with wrong intrinsics (Fig. 3 f-i)
#
# The controller believes K̂ = [410 0 200; 0 290 130; 0 0 1] instead of
# K = [320 0 160; 0 200 100; 0 0 1].

# %%
show_example("example2_khat.yaml")

# %% [markdown]
# ## Measured, next to what the paper claims

# %%
CLAIMS = {
    "example1.yaml": "all points kept; no S3; camera centre on a straight line",
    "example2.yaml": "all points kept; S3 reached",
    "example2_khat.yaml": "all points kept despite the wrong K̂",
}
rows = []
for (name, law), (_, _, s) in runs.items():
    rows.append(
        (
            name,
            law,
            "yes" if s["fov_kept"] else "no",
            f"{s['time_to_converge']:.1f} s" if s["converged"] else "no",
            "yes" if s["ticks"]["S3"] else "no",
            f"{s['path_length']:.3f} / {s['straight_line_length']:.3f}",
            CLAIMS[name] if law == "switching" else "(baseline)",
        )
    )
header = ("scenario", "law", "all points kept", "converged", "S3 reached", "path / straight (m)", "the paper")
table = "\n".join(
    ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(row) + " |" for row in rows]
)
print(table)

# %%
# The paper's claims, checked on these runs (a shortened run checks what it can reach).
e1, e2, e2k = (runs[(name, "switching")][2] for name in ("example1.yaml", "example2.yaml", "example2_khat.yaml"))
assert e1["fov_kept"] and e2["fov_kept"] and e2k["fov_kept"]
assert e1["ticks"]["S3"] == 0 and e2["ticks"]["S3"] > 0
assert e1["path_length"] <= 1.01 * e1["straight_line_length"]
if not QUICK:
    assert e1["converged"] and e2["converged"] and e2k["converged"]
    assert not runs[("example2.yaml", "pbvs")][2]["fov_kept"]

# %% [markdown]
# ## With a real camera's noise
#
# `example2_noise.yaml` is Example 2 with Gaussian pixel noise of 0.25 px on every
# measured point. The estimator refines the essential matrix over all points and reports
# a rotation only when the parallax is within the noise; the switching law then finishes
# inside A0 with IBVS (`controller.terminal_error`). Without that terminal phase the servo
# stays position-based to the end, and its error is what 8 noisy points can tell the
# essential matrix. The errors below are the true ones, from the simulated camera pose.


# %%
noisy = {}
for label, terminal in (("switching + terminal IBVS", None), ("switching, position-based to the end", 0.0)):
    scenario = load_scenario(DIAGRAMS / "example2_noise.yaml")
    if terminal is not None:
        scenario.controller.terminal_error = terminal
    if QUICK:
        scenario.simulation.duration = 30.0
    noisy[label] = scenario, simulate(scenario)

fig, axes = plt.subplots(1, 2, figsize=(13, 3.6))
for label, (_, trajectory) in noisy.items():
    draw_errors(axes, trajectory, label)
fig.suptitle("Example 2 with 0.25 px of pixel noise: the true errors")
fig.tight_layout()

for label, (scenario, trajectory) in noisy.items():
    last = trajectory.time >= trajectory.time[-1] - 20.0
    position = np.linalg.norm(trajectory.camera_position[last], axis=1)
    rotation = rotation_angles(trajectory.camera_rotation[last])
    summary = summarize(trajectory, scenario)
    print(
        f"{label}: over the last 20 s at most {1e3 * position.max():.2f} mm and "
        f"{np.degrees(rotation.max()):.3f} deg off; {summary['switches']} switches; "
        f"every point kept: {summary['fov_kept']}"
    )

# %% [markdown]
# ## Every law from Example 2's start
#
# Twenty years on, the usual way to keep points in view is a control barrier function: a QP
# changes a nominal servo twist as little as possible so that every point stays a margin
# inside the image, for every depth in an interval (`drake_vs/core/barrier.py`). The laws
# `cbf` (PBVS filtered) and `cbf_ibvs` (IBVS filtered) run here from Example 2's start
# beside the switching law, the unfiltered baselines and every other registered law
# (`drake_vs.core.laws.LAWS`, docs/laws.md: *Every law side by side*), with the settings of
# `diagrams/example2_cbf.yaml` (Example 2's gains; a 5 px margin, the outer band's width).
# FILTERED marks the ticks at which the filter changed the nominal twist.

# %%
compared = [run("example2_cbf.yaml", law) for law in laws.LAWS]
fig = plt.figure(figsize=(16, 9), layout="constrained")
draw_law_comparison(fig, compared)

for _, _, summary in compared:
    converged = f"converged at {summary['time_to_converge']:.1f} s" if summary["converged"] else "not converged"
    print(
        f"{summary['law']:>10}: {converged}; every point kept: {summary['fov_kept']} "
        f"(closest {summary['min_margin_px']:.1f} px from the border); filtered ticks: {summary['ticks']['FILTERED']}; "
        f"final error {1e3 * summary['final_position_error']:.2f} mm"
    )
