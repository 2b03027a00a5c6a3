"""A policy in place of the servo law, in the servo's own diagram, stepped from outside.

A `PolicyRun` runs a scenario with the law named `policy`: at each control tick with a
fresh frame it hands out what a law is handed, as an observation, and waits for the
twist. Everything around the law is the servo core's, as for every law: the camera's
chain, the ticks without a fresh frame (HOLD: zero twist, no observation), the stop
threshold (CONVERGED) and the carrier. A scripted policy that computes what a law
computes gives that law's run. The Gymnasium environment (drake_vs.gym) and the
benchmark's `--policy` (run_policy) both step a PolicyRun.

Observation (a dict; pixels [px], in the true image):
  pixels (n, 2): each point now, where the frame saw it, brought forward to the tick
    over the camera's motion since its exposure (as measured, without latency); where
    it was last estimated when it is not seen;
  visible (n,): 1 where the point was seen where the servo predicted it (consistent);
  desired (n, 2): the desired view; desired_depths (n,) [m]: the points' depths there;
  K (3, 3): the controller's intrinsics estimate K_hat;
  image (H, W, 3) uint8, with image=True: the rendered frame the pixels were found in
    (camera.measurement rendered, without latency or lost frames).
Action: the twist [omega; v] of the camera frame C, in C [rad/s; m/s], (6,).

A run in which no frame ever arrives holds throughout, as a law's does: the policy is
never asked for an action, and the run's one observation sees no point (visible all 0,
pixels 0: none was ever estimated).

The simulation runs in a thread of its own, which waits for each action; a run is
stepped from one thread.
"""

import dataclasses
import importlib
import queue
import sys
import threading
from pathlib import Path

import numpy as np

from drake_vs.command_line import Interrupted
from drake_vs.core.camera import normalize_visible
from drake_vs.core.law import KNOWN, Law, View, checked_twist
from drake_vs.core.switching import S1, Mode, ibvs_twist
from drake_vs.diagram import simulate
from drake_vs.scenario.files import ScenarioError, error_line, python_module
from drake_vs.scenario.quantities import desired_view
from drake_vs.scenario.schema import Scenario

POLICY = "policy"  # the law name of a policy
_RUNS: dict[int, "PolicyRun"] = {}  # the run stepping each simulation thread
_HOLD = int(Mode.HOLD)


class _Closed(Exception):
    """Ends a simulation whose run was stopped."""


def _step(_spec, _params, view: View, memory: np.ndarray):
    """The law named policy: HOLD without a fresh frame; else S1 and the run's action."""
    if not view.fresh:
        return _HOLD, np.zeros(6), memory
    run = _RUNS.get(threading.get_ident())
    if run is None:
        raise ScenarioError(f"the law {POLICY!r} is a policy's: run it through drake_vs.policy.PolicyRun")
    return S1, run._exchange(run._observation(view.pixels, view.consistent)), memory


KNOWN[POLICY] = Law(POLICY, _step)


def with_policy(scenario: Scenario) -> Scenario:
    """The scenario with the law named policy."""
    return dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, law=POLICY))


class PolicyRun:
    """One run of a scenario (its controller.law policy) stepped observation by action:
    start() -> (observation, ended), then act(twist) -> (observation, ended) until it
    has ended; then `trajectory` holds the run (results.trajectory.Trajectory), and the
    observation given at the end is the last one again (with no frame in the whole run,
    start() ends it with one that sees no point). stop() ends a run under way."""

    def __init__(self, scenario: Scenario, image: bool = False):
        if image and (
            scenario.camera.measurement != "rendered" or scenario.camera.latency or scenario.camera.frame_drop
        ):
            raise ValueError("the image observation needs a rendered camera without latency or lost frames")
        self.scenario, self.image = scenario, image
        self._desired = desired_view(scenario)  # the goal's pixels (n, 2), in every observation
        self.trajectory = None
        self._last = None
        self._spec = self._detector = None
        self._to_run, self._to_sim = queue.Queue(maxsize=1), queue.Queue(maxsize=1)
        self._thread = threading.Thread(target=self._simulate, daemon=True)

    def start(self):
        self._thread.start()
        return self._receive()

    def act(self, twist: np.ndarray):
        """Hands the twist for this tick to the simulation; the next observation."""
        if self.trajectory is not None or not self._thread.is_alive():
            raise RuntimeError("the run has ended")
        self._to_sim.put(twist)
        return self._receive()

    def stop(self) -> None:
        if self._thread.is_alive():
            self._to_sim.put(None)
            self._thread.join()

    def _simulate(self) -> None:
        _RUNS[threading.get_ident()] = self
        try:
            result = simulate(self.scenario, until_settled=True, built=self._built)
        except _Closed:
            return
        except BaseException as e:  # handed to the thread that steps the run
            result = e
        finally:
            _RUNS.pop(threading.get_ident(), None)
        self._to_run.put(("end", result))

    def _built(self, servo) -> None:
        self._spec = servo.spec
        if self.image:
            self._detector = servo.diagram.GetSubsystemByName("marker_detector")

    def _observation(self, pixels: np.ndarray, visible: np.ndarray) -> dict:
        """The observation of the points' pixels (n, 2) [px] and which are visible (n,)."""
        obs = {
            "pixels": pixels.copy(),
            "visible": visible.astype(np.int8),
            "desired": self._desired.copy(),
            "desired_depths": self._spec.depths_desired.copy(),
            "K": self._spec.K_hat.copy(),
        }
        if self.image:
            obs["image"] = self._detector.image.data[..., :3].copy()
        return obs

    def _exchange(self, obs: dict) -> np.ndarray:
        """In the simulation's thread: hands the observation over, waits for the action."""
        self._to_run.put(("observation", obs))
        twist = self._to_sim.get()
        if twist is None:
            raise _Closed
        return twist

    def _receive(self):
        kind, value = self._to_run.get()
        if kind == "observation":
            self._last = value
            return value, False
        self._thread.join()
        if isinstance(value, BaseException):
            raise value
        self.trajectory = value
        if self._last is None:  # no frame arrived: the policy was never asked
            self._last = self._observation(np.zeros_like(self._desired), np.zeros(len(self._desired), bool))
        return self._last, True


def run_policy(scenario: Scenario, policy):
    """The scenario run with the policy (observation -> twist) for its law: its
    Trajectory. A policy that fails, or answers with what is not a twist, is a
    ScenarioError."""
    run = PolicyRun(with_policy(scenario))
    try:
        obs, ended = run.start()
        while not ended:
            try:
                action = policy(obs)
            except (Exception, SystemExit, KeyboardInterrupt) as e:  # a policy may fail in any way; each in a line
                raise ScenarioError(f"the policy failed: {error_line(e)}") from None
            try:
                twist = checked_twist(action)
            except (ValueError, TypeError) as e:
                raise ScenarioError(f"the policy's action: {e}") from None
            obs, ended = run.act(twist)
        return run.trajectory
    finally:
        run.stop()


def load_policy(reference: str):
    """The callable of "module:callable" or "/path/file.py:callable"; ValueError naming
    the problem."""
    module_name, _, name = reference.rpartition(":")
    if not module_name or not name.isidentifier():
        raise ValueError(f"{reference!r} is not module:callable (or file.py:callable)")
    if module_name.endswith(".py") and not Path(module_name).is_file():
        raise ValueError(f"{module_name} is not a file")
    if module_name.endswith(".py"):
        key = "drake_vs_policy_" + str(abs(hash(module_name)))
        module = sys.modules.get(key) or python_module(module_name, key, "policy file")
    else:
        try:
            module = importlib.import_module(module_name)
        except Interrupted:
            raise
        except (Exception, SystemExit, KeyboardInterrupt) as e:  # a policy's module may fail in any way; each in a line
            raise ValueError(f"{module_name}: {error_line(e)}") from None
    policy = getattr(module, name, None)
    if not callable(policy):
        raise ValueError(f"{module_name} has no callable {name}")
    return policy


def policy_file(reference: str) -> Path | None:
    """The file a loaded policy's code was read from: its file.py, or its module's file
    (None for a module without one)."""
    module_name = reference.rpartition(":")[0]
    if module_name.endswith(".py"):
        return Path(module_name)
    file = getattr(sys.modules.get(module_name), "__file__", None)
    return Path(file) if file else None


def policy_reference(text: str, folder: Path) -> str:
    """A policy "module:callable", or "file.py:callable" with the file made absolute
    (relative to folder)."""
    module, _, name = text.rpartition(":")
    if module.endswith(".py"):
        module = str((Path(folder) / module).resolve())
    return f"{module}:{name}"


def ibvs_policy(obs: dict) -> np.ndarray:
    """A scripted policy: IBVS, -0.1 L^+ (m - m*) on the visible points at the desired
    depths (the ibvs law's, with the benchmark's image gain); zero with fewer than 4."""
    seen = obs["visible"] > 0
    if seen.sum() < 4:
        return np.zeros(6)
    K_inv = np.linalg.inv(obs["K"])
    m = normalize_visible(obs["pixels"], seen, K_inv)
    m_desired = normalize_visible(obs["desired"], seen, K_inv)
    return ibvs_twist(m, m_desired, obs["desired_depths"][seen], 0.1)
