"""What a servo law is: its name, its parameters, its memory and its step.

A law is one module that builds a `Law` and is registered in `drake_vs.core.laws` with
one line. At every control tick the servo core (core.servo) brings the estimate forward
to now and hands the law a `View`; the law answers (mode, twist, memory). Everything
around it is the core's, the same for every law: a frame too old to act on, the stop
threshold (CONVERGED), a carrier that no longer follows (HOLD), the CBF safety filter
that wraps any law (`cbf_NAME`), and the acceleration bound.

Twists are [omega; v] in the current camera frame C [rad/s; m/s]; pixels use the true
image, normalised points the controller's intrinsics estimate K_hat.
"""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np


class View(NamedTuple):
    """What a law sees at a tick: the last estimate brought forward to the tick's time
    over the camera's motion since its frame's exposure (servo.brought_forward)."""

    time: float  # the tick's time [s]
    fresh: bool  # a frame recent enough to act on; without one, laws HOLD
    pixels: np.ndarray  # (n, 2) [px] each point now: brought forward where it was seen, else where last estimated
    visible: np.ndarray  # (n,) bool: seen in the frame (all False when not fresh)
    consistent: np.ndarray  # (n,) bool: seen where the prediction and the fit put it
    depths: np.ndarray  # (n,) [m] each point's depth now; nan where unknown
    r: np.ndarray  # (3,) [rad] exponential coordinates of R_CW, current C to desired W
    t_dir: np.ndarray  # (3,) unit vector along p_CW in C; zero unless status is OK
    t: np.ndarray  # (3,) [m] p_CW in C at the scale the desired depths give; zeros: unknown
    parallax: float  # [rad] the part of the image error due to translation
    error: float  # eq. (2) over the consistent points now [normalised units]; inf if none
    status: int  # the estimate's EstimateStatus
    motion: np.ndarray  # (6,) the camera's present twist [omega; v] (C), as the carrier achieved it
    # (n, 2) [px] each point now where the frame before and the camera's motion put it (nan:
    # no prediction): a seen point far from it may be a wrong match the gate let through
    predicted: np.ndarray


def no_memory(n: int, params) -> int:
    return 0


@dataclass(frozen=True)
class Law:
    """A servo law.

    step(spec, params, view, memory) -> (mode, twist, memory): the mode (a Mode, as an
    int), the twist [omega; v] (6,) (C) [rad/s; m/s] and the next memory vector, from
    the ServoSpec, the law's params, the tick's View and the memory vector (size
    memory_size(n, params), initial_memory(n, params) before the first tick). A law that is servoing
    reports S1 (or TERMINAL): the core marks it CONVERGED below the stop threshold.

    config: the dataclass of its scenario section `controller.<name>` (None: no
    section); params(scenario, config) -> what step receives, built once per scenario
    (default: the config itself, its defaults where the section is absent);
    check(config, scenario) -> a problem with the section in one line, or None.

    tick_bound(spec, params) -> (what, px): the image motion of a point over the latency
    and one tick that its guarantee rests on, and its name (assumption 1, which the core's
    guard enforces on every twist, core.speed; None: the outer band, as Table I's; a CBF
    law's is its filter's margin).
    tick(spec, params, memory, estimate, command, time, told) -> (command vector, memory):
    the same as the core's view, step, settled, command_vector and shape_command
    (servo.control; told: the last twist told), compiled as one kernel for speed; the
    core calls it when no filter wraps the law (None: step).
    filters: set by laws.with_safety_filter, the name of the law it filters (whose
    section it reads).
    """

    name: str
    step: Callable[[Any, Any, View, np.ndarray], tuple[int, np.ndarray, np.ndarray]]
    config: type | None = None
    params: Callable[[Any, Any], Any] | None = None
    check: Callable[[Any, Any], str | None] | None = None
    memory_size: Callable[[int, Any], int] = no_memory
    initial_memory: Callable[[int, Any], np.ndarray] | None = None
    tick_bound: Callable[[Any, Any], tuple[str, float]] | None = None
    tick: Callable[[Any, Any, np.ndarray, np.ndarray, np.ndarray, float, np.ndarray], tuple] | None = None
    filters: str | None = None  # the law this one passes through the CBF safety filter; None: unfiltered

    def first_memory(self, n: int, params) -> np.ndarray:
        """The memory vector before the first tick, for n points."""
        if self.initial_memory is not None:
            return self.initial_memory(n, params)
        return np.zeros(self.memory_size(n, params))

    def section(self, scenario) -> Any:
        """The law's configuration in a scenario: its `controller.<name>` section (a law
        of one's own: controller.law_parameters), its defaults where absent; None for a
        law without one. Raises TypeError for a parameter it does not have."""
        if self.config is None:
            return None
        section = getattr(scenario.controller, self.filters or self.name, None)
        if section is None:
            section = self.config(**scenario.controller.law_parameters)
        return section

    def params_of(self, scenario) -> Any:
        """What step receives, from a scenario."""
        section = self.section(scenario)
        return section if self.params is None else self.params(scenario, section)


FILTER_PREFIX = "cbf_"
# Every law this process knows, by name: the registered ones (core.laws fills it) and
# those loaded from a file of one's own (scenario.own_law.law_from_file).
KNOWN: dict[str, Law] = {}


def with_safety_filter(name: str, law: Law) -> Law:
    """The law through the CBF safety filter, under `name`; its parameters are the law's."""
    return dataclasses.replace(law, name=name, filters=law.name)


def find_law(name: str) -> Law | None:
    """The law of a scenario's controller.law, or None: a known name, or cbf_NAME for a
    known law NAME that is not itself filtered."""
    if name in KNOWN:
        return KNOWN[name]
    base = KNOWN.get(name.removeprefix(FILTER_PREFIX)) if name.startswith(FILTER_PREFIX) else None
    return with_safety_filter(name, base) if base is not None and base.filters is None else None


# The largest component of a twist that a law of one's own or a policy may answer [rad/s,
# m/s]: no camera moves so fast, and a twist of 1e300 would overflow the camera's motion.
MAX_SPEED = 1000.0


def checked_twist(value, what: str = "an action") -> np.ndarray:
    """value as a twist (6,); ValueError naming `what` unless it is 6 finite real numbers,
    each at most MAX_SPEED in magnitude."""
    raw = np.asarray(value) if value is not None else None
    if raw is None or raw.shape != (6,) or raw.dtype.kind not in "iuf" or not np.all(np.isfinite(raw)):
        said = "None" if raw is None else f"{raw.dtype} of shape {raw.shape}: {raw.tolist()}"
        raise ValueError(f"{what} must be a finite twist [omega; v] of 6 real numbers, got {said}"[:300])
    if np.max(np.abs(raw)) > MAX_SPEED:
        said = f"{what} must be at most {MAX_SPEED:g} in every component [rad/s, m/s], got {raw.tolist()}"
        raise ValueError(said[:300])
    return raw.astype(float)
