"""A Gymnasium environment on the servo's own diagram, a policy in place of the law.

`ServoEnv` steps a `PolicyRun` (drake_vs.policy: the observation and the action are
described there): one step is one control tick with a fresh frame. Its episodes are the
benchmark's tasks and random starts (drake_vs.benchmark), or one scenario.

Action space: each twist component within the budget, controller.max_twist ([rad/s,
m/s]; the largest among the episodes'), or MAX_SPEED (drake_vs.core.law) where an
episode has none; with normalized_actions, [-1, 1] for the same bound. An action
outside the space is refused (ValueError), as a twist that is not 6 finite numbers is;
within it, the budget scales the twist's |omega| and |v| as it does every law's.

Reward, per step: -(the mean distance of the visible points to their desired pixels,
px) / 100, less 1 for each point not visible. An episode ends (terminated) when the run
does: converged for the scenario's settle_time, or the carrier stopped; it is truncated
at the scenario's duration. One in which no frame arrives ends at reset (info["ended"]),
its observation seeing no point.
"""

import contextlib
from collections.abc import Mapping
from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces

from drake_vs.core.law import MAX_SPEED, checked_twist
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
    fixed tasks and the random starts. image: the rendered frame in the observation too.
    normalized_actions: actions in [-1, 1], times the bound of the action space."""

    metadata = {"render_modes": []}

    def __init__(
        self, scenario: Scenario | None = None, benchmark=None, image: bool = False, normalized_actions: bool = False
    ):
        self.run: PolicyRun | None = None  # the episode's: its scenario, and its trajectory once ended
        if scenario is not None:
            self._episodes = [("", "", lambda: scenario, None, scenario.controller.max_twist)]
        else:
            self._episodes = _benchmark_episodes(benchmark)
        first = self._episodes[0][2]()
        sizes = sorted({episode[3] for episode in self._episodes} - {None})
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
        bound = action_bound([episode[4] for episode in self._episodes])
        self._scale = bound if normalized_actions else np.ones(6)  # what an action is multiplied by
        self.action_space = spaces.Box(-bound / self._scale, bound / self._scale, (6,), np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.close()
        self.run = PolicyRun(with_policy(self._episode({} if options is None else options)), self._image)
        obs, ended = self.run.start()
        return obs, {"ended": ended}

    def step(self, action):
        if self.run is None or self.run.trajectory is not None:
            raise RuntimeError("call reset() before step(), and again once an episode has ended")
        obs, ended = self.run.act(self._twist(action))
        end = self.run.trajectory.time[-1] + 1.5 * self.run.scenario.controller.period if ended else 0.0
        truncated = ended and end >= self.run.scenario.simulation.duration
        return obs, reward(obs), ended and not truncated, truncated, {}

    def close(self):
        if self.run is not None:
            self.run.stop()

    def __del__(self):  # an environment dropped without close(): its simulation's thread ends with it
        with contextlib.suppress(Exception):  # half made, or at exit: nothing to end, nowhere to say so
            self.close()

    def __deepcopy__(self, _memo):
        raise TypeError("a ServoEnv cannot be copied (its episode runs in a thread): make another ServoEnv")

    def _twist(self, action) -> np.ndarray:
        """The twist of an action; ValueError unless it is in the action space."""
        raw = checked_twist(action)
        if np.any(np.abs(raw) > self.action_space.high):
            said = f"an action must be within the action space, ±{self.action_space.high.tolist()}, got {raw.tolist()}"
            raise ValueError(said[:300])
        return raw * self._scale

    def _episode(self, options) -> Scenario:
        if not isinstance(options, Mapping):
            raise ValueError(f"reset's options must be a mapping, e.g. {{'task': NAME}}; got {type(options).__name__}")
        unknown = sorted(set(options) - {"task", "variant"}, key=str)
        if unknown:
            raise ValueError(f"reset's options take 'task' and 'variant'; got {', '.join(map(repr, unknown))}")
        if "variant" in options and "task" not in options:
            raise ValueError("reset's option 'variant' picks a variant of a task: give 'task' too")
        if "task" in options:
            wanted = (options["task"], options.get("variant", "nominal"))
            matches = [make for task, variant, make, *_ in self._episodes if (task, variant) == wanted]
            if not matches:
                raise ValueError(f"the benchmark has no task {wanted[0]!r} in variant {wanted[1]!r}")
            return matches[0]()
        return self._episodes[int(self.np_random.integers(len(self._episodes)))][2]()


def action_bound(budgets: list) -> np.ndarray:
    """The largest of each twist component [omega; v] (6,) that budgets (each a
    controller.max_twist [rad/s, m/s], or None: MAX_SPEED) allow."""
    rates = [budget if budget is not None else (MAX_SPEED, MAX_SPEED) for budget in budgets]
    return np.repeat(np.max(np.asarray(rates, dtype=float), axis=0), 3)


def _benchmark_episodes(path) -> list:
    """(task, variant, make its scenario, its number of points, its budget) of each run of
    the benchmark's fixed tasks and random starts (its sweeps, drake_vs.benchmark.parts),
    the law aside."""
    from drake_vs.benchmark import load_benchmark, parts
    from drake_vs.scenario.checks import load_scenario
    from drake_vs.scenario.shipped import resolve
    from drake_vs.sweep import trial_scenario, trials, with_base_values

    path = Path(path) if path is not None else resolve("benchmark", "benchmark")
    episodes = []
    for part in parts(load_benchmark(path), path.parent, laws=[POLICY]):
        base = load_scenario(part.sweep.base)
        sweep = with_base_values(part.sweep, base)
        budget = sweep.budget.max_twist if sweep.budget is not None else base.controller.max_twist
        for trial in trials(sweep):
            name = part.tasks[trial.index].name if part.tasks is not None else f"start_{trial.index}"
            make = lambda sweep=sweep, base=base, trial=trial: trial_scenario(base, sweep, trial)  # noqa: E731
            episodes.append((name, part.variant, make, len(target_points(base)), budget))
    return episodes


gymnasium.register(id="drake_vs/Servo-v0", entry_point="drake_vs.gym:ServoEnv")
