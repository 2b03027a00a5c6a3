"""A law of one's own: the Python file a scenario's controller.law_file names, which
defines LAW (a drake_vs.core.laws.Law), loaded once per process.

Its functions are the user's code, called inside the servo, where any of them may fail
in any way (SystemExit and KeyboardInterrupt too) or answer nonsense at any tick. Each
call is checked: a failure, a first memory that is not a vector, or a step (or tick)
whose mode is not a Mode, whose twist is not 6 finite numbers of at most MAX_SPEED
(core.law.checked_twist), or whose memory has another size than the one it was handed,
is a ScenarioError naming the file and the problem in one line.
"""

import dataclasses
import hashlib
import numbers
from pathlib import Path

import numpy as np

from drake_vs.core.law import FILTER_PREFIX, KNOWN, Law, checked_twist, find_law
from drake_vs.core.servo import Command
from drake_vs.core.switching import Mode
from drake_vs.scenario.files import ScenarioError, error_line, python_module

_OWN: dict[str, Law] = {}  # the laws of one's own loaded in this process, by file
_MODES = frozenset(int(mode) for mode in Mode)
_FAILS = (Exception, SystemExit, KeyboardInterrupt)  # how the user's code may fail; each is told in a line


def law_from_file(path: str) -> Law:
    """The LAW that a Python file of one's own defines, loaded once per process, each of
    its functions checked (checked_law); raises ScenarioError naming the problem (the
    file's own errors included)."""
    key = str(Path(path).resolve())
    if key in _OWN:
        return _OWN[key]
    if Path(key).suffix != ".py" or not Path(key).is_file():
        raise ScenarioError(f"{path} is not a Python file (.py)")
    module = python_module(key, "drake_vs_own_law_" + hashlib.sha256(key.encode()).hexdigest()[:12], "law file")
    law = getattr(module, "LAW", None)
    if not isinstance(law, Law):
        raise ScenarioError(f"{path} defines no LAW (a drake_vs.core.laws.Law)")
    if not law.name.isidentifier() or law.name.startswith(FILTER_PREFIX):
        raise ScenarioError(
            f"{path}: its law's name must be an identifier not starting {FILTER_PREFIX}, got {law.name!r}"
        )
    if find_law(law.name) is not None and KNOWN.get(law.name) is not law:
        raise ScenarioError(f"{path}: its law's name {law.name!r} is taken; give it another")
    _OWN[key] = KNOWN[law.name] = checked_law(law, path)
    return _OWN[key]


def checked_law(law: Law, path) -> Law:
    """The law with every call into it checked, its failures ScenarioErrors naming path."""
    calls = {name: _guarded(getattr(law, name), path, name) for name in ("params", "check", "tick_bound")}
    return dataclasses.replace(
        law,
        step=_checked_step(law.step, path),
        initial_memory=_checked_first_memory(law, path),
        tick=_checked_tick(law.tick, path) if law.tick is not None else None,
        **{name: call for name, call in calls.items() if call is not None},
    )


def _guarded(call, path, name: str):
    """call, whose failures are ScenarioErrors; None for None."""
    if call is None:
        return None

    def guarded(*args):
        try:
            return call(*args)
        except _FAILS as e:
            raise ScenarioError(f"{path}: LAW.{name} failed: {error_line(e)}") from None

    return guarded


def _checked_first_memory(law: Law, path):
    """The law's memory before the first tick (Law.first_memory), checked to be a vector."""

    def first_memory(n: int, params) -> np.ndarray:
        try:
            memory = np.asarray(law.first_memory(n, params), dtype=float)
        except _FAILS as e:
            raise ScenarioError(f"{path}: LAW's first memory failed: {error_line(e)}") from None
        if memory.ndim != 1:
            raise ScenarioError(f"{path}: LAW's first memory must be a vector, got shape {memory.shape}")
        return memory

    return first_memory


def _checked_step(step, path):
    """step, its answer checked at every tick."""

    def checked(spec, params, view, memory):
        try:
            answer = step(spec, params, view, memory)
        except _FAILS as e:
            raise ScenarioError(f"{path}: LAW.step failed at t = {view.time:.3f} s: {error_line(e)}") from None
        try:
            if not isinstance(answer, (tuple, list)) or len(answer) != 3:
                raise ValueError(f"it must answer (mode, twist, memory), got {_described(answer)}")
            mode, twist, after = answer
            return _mode(mode, "its mode"), checked_twist(twist, "its twist"), _memory(after, memory)
        except (ValueError, TypeError) as e:
            raise ScenarioError(f"{path}: LAW.step at t = {view.time:.3f} s: {e}") from None

    return checked


def _checked_tick(tick, path):
    """tick, its command vector and memory checked at every tick."""

    def checked(spec, params, memory, estimate, command, time, told):
        try:
            result, after = tick(spec, params, memory, estimate, command, time, told)
        except _FAILS as e:
            raise ScenarioError(f"{path}: LAW.tick failed at t = {time:.3f} s: {error_line(e)}") from None
        try:
            result = np.asarray(result, dtype=float)
            if result.shape != command.shape:
                raise ValueError(f"its command must be a vector of {command.size} numbers, got shape {result.shape}")
            _mode(result[Command.MODE], "its command's mode")
            checked_twist(result[Command.TWIST : Command.TWIST + 6], "its command's twist")
            return result, _memory(after, memory)
        except (ValueError, TypeError) as e:
            raise ScenarioError(f"{path}: LAW.tick at t = {time:.3f} s: {e}") from None

    return checked


def _mode(value, what: str) -> int:
    if not isinstance(value, numbers.Real) or value not in _MODES:
        modes = ", ".join(f"{mode.value} {mode.name}" for mode in Mode)
        raise ValueError(f"{what} must be one of Mode ({modes}), got {_described(value)}")
    return int(value)


def _memory(value, before: np.ndarray) -> np.ndarray:
    memory = np.asarray(value, dtype=float)
    if memory.shape != before.shape:
        raise ValueError(f"its memory must be a vector of {before.size} numbers, as handed, got shape {memory.shape}")
    return memory


def _described(value) -> str:
    """A value a law answered, in a few words."""
    sized = f" of {len(value)}" if isinstance(value, (tuple, list)) else ""
    return f"{type(value).__name__}{sized} {str(value)[:100]}"
