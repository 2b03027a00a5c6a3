"""What the commands share: errors as one line with exit status 2, number arguments, output
paths taken as the folder they name, the signals that stop a command, and its heavy
imports."""

import argparse
import contextlib
import gc
import os
import signal
import sys
from pathlib import Path


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2."""

    def error(self, message):
        self.exit(2, one_line(f"{self.prog}: error: {message}") + "\n")


def one_line(message: str) -> str:
    """A message as one line (a path may hold a newline)."""
    return message.replace("\n", "\\n")


def fail(prog: str, message: str) -> int:
    """Prints `prog: error: message` as one line on stderr; the exit status of bad input, 2."""
    print(one_line(f"{prog}: error: {message}"), file=sys.stderr)
    return 2


def print_listing(text: str) -> None:
    """Prints text on stdout; a reader that closes early (`| head -1`) ends it quietly."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing left to flush at exit


class NameList(argparse.Action):
    """An option's names (nargs="+"), comma-separated (a,b,c) or space-separated, as one list."""

    def __call__(self, parser, namespace, values, option_string=None):
        names = [name.strip() for value in values for name in value.split(",")]
        if not all(names):
            parser.error(f"argument {option_string}: an empty name in {' '.join(values)!r}: give them as a,b,c")
        setattr(namespace, self.dest, names)


def positive(kind=float, at_most=float("inf")):
    """An argparse type: a finite, positive number of `kind`, at most `at_most`."""

    def parse(text: str):
        value = kind(text)
        if not 0 < value < float("inf"):
            raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
        if value > at_most:
            raise argparse.ArgumentTypeError(f"must be at most {at_most:g}, got {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


def output_path(text: str) -> Path:
    """An output path as the place it names: '..' taken against the folders that exist
    (os.path.realpath), so that nothing is made for a folder the path only passes
    through ('new/sub/../..' is the current folder). A symbolic link as the last part
    is kept, for the caller to refuse."""
    path = Path(text)
    parent = Path(os.path.realpath(path.parent))
    if path.name in ("", ".", ".."):
        return Path(os.path.realpath(path))
    return parent / path.name


class Interrupted(BaseException):
    """Ctrl-C or SIGTERM: the command stops with nothing written. A BaseException, as
    KeyboardInterrupt is, so that no `except Exception` of the code it unwinds keeps it."""


STOP_SIGNALS = {signal.SIGINT: ("interrupted", 130), signal.SIGTERM: ("terminated", 143)}


class StopRequest:
    """Ctrl-C and SIGTERM while a command runs. Outside `deferred()` the first signal
    raises Interrupted at once: reading, checking and writing are Python code that
    unwinds cleanly. Inside, it only sets the request, which the simulation polls
    between its stretches of ticks (`is_set`): an exception must not unwind Drake's C++
    simulator or a compiled kernel; leaving `deferred()` with a request pending raises
    it. A second signal inside, when the first has not stopped it (a law whose step
    blocks), ends the process at once, saying so in one line as `prog`. Later signals,
    while the command stops, are only counted, as they are after `silence()`."""

    def __init__(self, prog: str = ""):
        self.prog = prog
        self.received: list[int] = []
        self._deferring = False
        self._raised = False

    def handle(self, signum, _frame):
        self.received.append(signum)
        if not self._deferring:
            self.check()
        elif len(self.received) > 1 and not self._raised:
            what, status = STOP_SIGNALS[signum]
            print(f"{self.prog}: {what} again; stopped at once, no results written", file=sys.stderr, flush=True)
            os._exit(status)  # nothing is written inside deferred(), and nothing can unwind from here

    def is_set(self) -> bool:
        return bool(self.received)

    def check(self) -> None:
        """Raises Interrupted if a stop was requested and not yet raised."""
        if self.received and not self._raised:
            self._raised = True
            raise Interrupted

    def silence(self) -> None:
        """From now on, signals are only counted."""
        self._raised = True

    @contextlib.contextmanager
    def deferred(self):
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False
        self.check()


def run_interruptible(prog: str, run) -> int:
    """run(stops) -> exit status, where stops is the StopRequest of Ctrl-C and SIGTERM.
    One line and exit status 130 or 143 when a signal stops it. The handlers are in place
    before the heavy imports, which `run` therefore makes."""
    stops = StopRequest(prog)
    previous = {signum: signal.signal(signum, stops.handle) for signum in STOP_SIGNALS}
    try:
        return run(stops)
    except Interrupted:
        what, status = STOP_SIGNALS[stops.received[0]]
        print(f"{prog}: {what}; no results written", file=sys.stderr)
        return status
    finally:
        restore_signals(stops, previous)


def restore_signals(stops: StopRequest, previous: dict) -> None:
    """The handlers before the command's, unless a signal stopped it: then the process is
    ending, and a second signal, while the interpreter tears down its modules (a fraction
    of a second), is ignored rather than killing it with another exit status."""
    for signum, handler in previous.items():
        signal.signal(signum, signal.SIG_IGN if stops.is_set() else handler)


@contextlib.contextmanager
def lasting_imports():
    """Around a command's heavy imports, whose objects live as long as the process: the
    garbage collector is off while they are made, and its full passes skip them after
    (gc.freeze)."""
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        gc.enable()


def compile_notice(prog: str) -> None:
    """Says once on stderr, when numba starts compiling a kernel (a first run; a cached
    kernel loads without it), that it is doing so: about 40 s of silence otherwise."""
    from numba.core import event

    class Notice(event.Listener):
        said = False

        def on_start(self, _event):
            if not self.said:
                self.said = True
                print(
                    f"{prog}: compiling the servo's kernels (numba, first run only; about a minute)...", file=sys.stderr
                )

        def on_end(self, _event):
            pass

    event.register("numba:compile", Notice())
