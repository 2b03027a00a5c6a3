"""A Gymnasium environment on the servo's own diagram, a policy in place of the law.

`ServoEnv` steps a `PolicyRun` (drake_vs.policy: the observation and the action are
described there): one step is one control tick with a fresh frame. Its episodes are the
benchmark's tasks and random starts (drake_vs.benchmark), or one scenario.

Reward, per step: -(the mean distance of the visible points to their desired pixels,
px) / 100, less 1 for each point not visible. An episode ends (terminated) when the run
does: converged for the scenario's settle_time, or the carrier stopped; it is truncated
at the scenario's duration.
"""

from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces

from drake_vs.core.law import checked_twist
from drake_vs.policy import POLICY, PolicyRun, with_policy
from drake_vs.scenario.quantities import target_points
from drake_vs.scenario.schema import Scenario


def reward(obs: dict) -> float:
    """-(mean pixel distance of the visible points to the desired view) / 100, less 1 per
    point not visible."""
    seen = obs["visible"] > 0
    distance = np.linalg.norm(obs["pixels"][seen] - obs["desired"][seen], axis=1).mean() if seen.any() else 0.0
    return -float(distance) / 100.0 - float(np.count_nonzero(~seen))


class ServoEnv(gymnasium.Env):
    """The servo's diagram with a policy for its law (drake_vs.policy).

    scenario: a Scenario, run as it is but for its law; default: the benchmark's runs
    (`benchmark`, a benchmark file; default: the shipped one), one an episode:
    reset(options={"task": NAME}) picks one by name (or {"task": NAME, "variant":
    VARIANT}), else one is drawn from the environment's random generator, among the
    fixed tasks and the random starts. image: the rendered frame in the observation too."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: Scenario | None = None, benchmark=None, image: bool = False):
        self.run: PolicyRun | None = None  # the episode's: its scenario, and its trajectory once ended
        self._episodes = [("", "", lambda: scenario, None)] if scenario is not None else _benchmark_episodes(benchmark)
        first = self._episodes[0][2]()
        sizes = sorted({n for _, _, _, n in self._episodes} - {None})
        if len(sizes) > 1:
            raise ValueError(f"the benchmark's scenes have {sizes} points: a Gymnasium space is of one size")
        self._image = image
        PolicyRun(first, image)  # checks that the scenario can give what is asked
        n = len(target_points(first))
        box = lambda *shape: spaces.Box(-np.inf, np.inf, shape, np.float64)  # noqa: E731
        frame = (first.camera.height, first.camera.width, 3)
        self.observation_space = spaces.Dict(
            {"pixels": box(n, 2), "visible": spaces.MultiBinary(n), "desired": box(n, 2)}
            | {"desired_depths": box(n), "K": box(3, 3)}
            | ({"image": spaces.Box(0, 255, frame, np.uint8)} if image else {})
        )
        self.action_space = box(6)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.close()
        self.run = PolicyRun(with_policy(self._episode(options or {})), self._image)
        obs, ended = self.run.start()
        return obs, {"ended": ended}

    def step(self, action):
        if self.run is None or self.run.trajectory is not None:
            raise RuntimeError("call reset() before step(), and again once an episode has ended")
        obs, ended = self.run.act(checked_twist(action))
        end = self.run.trajectory.time[-1] + 1.5 * self.run.scenario.controller.period if ended else 0.0
        truncated = ended and end >= self.run.scenario.simulation.duration
        return obs, reward(obs), ended and not truncated, truncated, {}

    def close(self):
        if self.run is not None:
            self.run.stop()

    def __del__(self):  # an environment dropped without close(): its simulation's thread ends with it
        self.close()

    def _episode(self, options: dict) -> Scenario:
        if "task" in options:
            wanted = (options["task"], options.get("variant", "nominal"))
            matches = [make for task, variant, make, _ in self._episodes if (task, variant) == wanted]
            if not matches:
                raise ValueError(f"the benchmark has no task {wanted[0]!r} in variant {wanted[1]!r}")
            return matches[0]()
        return self._episodes[int(self.np_random.integers(len(self._episodes)))][2]()


def _benchmark_episodes(path) -> list:
    """(task, variant, make its scenario, its number of points) of each run of the
    benchmark's fixed tasks and random starts (its sweeps, drake_vs.benchmark.parts), the
    law aside."""
    from drake_vs.benchmark import load_benchmark, parts
    from drake_vs.scenario.checks import load_scenario
    from drake_vs.scenario.shipped import resolve
    from drake_vs.sweep import trial_scenario, trials, with_base_values

    path = Path(path) if path is not None else resolve("benchmark", "benchmark")
    episodes = []
    for part in parts(load_benchmark(path), path.parent, laws=[POLICY]):
        base = load_scenario(part.sweep.base)
        sweep = with_base_values(part.sweep, base)
        for trial in trials(sweep):
            name = part.tasks[trial.index].name if part.tasks is not None else f"start_{trial.index}"
            make = lambda sweep=sweep, base=base, trial=trial: trial_scenario(base, sweep, trial)  # noqa: E731
            episodes.append((name, part.variant, make, len(target_points(base))))
    return episodes


gymnasium.register(id="drake_vs/Servo-v0", entry_point="drake_vs.gym:ServoEnv")
