"""What the commands share: arguments parsed with units, checks before anything runs, progress, provenance."""

import argparse
import contextlib
import json
import math
import signal
import sys
import threading
import time

from pneumanip._csv import MAX_FILE_BYTES
from pneumanip.cli.outputs import (  # noqa: F401  (the commands reach them from here)
    EXIT_PIPE,
    GuardedStdout,
    NamedOutput,
    OutputFile,
    StdoutError,
    check_distinct,
    check_writable,
    finish,
    write_atomic,
)
from pneumanip.errors import ConfigError

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
MAX_PARAMS_BYTES = MAX_FILE_BYTES

STOP_SIGNALS = ("SIGTERM", "SIGHUP")
"""Signals that stop a command as Ctrl-C does: ``timeout``, container stops, systemd, batch schedulers,
a closed terminal."""


class Stopped(KeyboardInterrupt):
    """Raised in the main thread by a signal of :data:`STOP_SIGNALS`, so that everything that handles
    Ctrl-C (a recording finished, finished runs kept, tune's best written) handles it too."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_stopped: list[int] = []
_again: list[bool] = [False]  # the first raise was lost in a C callback: raise it once more


def _on_stop_signal(signum, frame):
    if _stopped and not _again[0]:  # the first one stops the work; a second must not break the clean-up it started
        return
    _again[0] = False
    if not _stopped:
        _stopped.append(signum)
    raise Stopped(signum)


def _raise_again(hook):
    """``sys.unraisablehook`` that re-delivers Ctrl-C or a stop signal whose exception was raised inside a C
    callback (numba compiling through llvmlite's callbacks), which can only print it: the work would go on."""

    def on_unraisable(info):
        if not isinstance(info.exc_value, KeyboardInterrupt):
            return hook(info)
        import _thread

        stopped = isinstance(info.exc_value, Stopped)
        _again[0] = stopped
        _thread.interrupt_main(info.exc_value.signum if stopped else signal.SIGINT)  # at the next Python line

    return on_unraisable


def install_stop_handlers() -> None:
    """Make SIGTERM and SIGHUP raise :class:`Stopped` (again: ``ray.init`` installs its own).

    A signal the process was started ignoring (``nohup``) stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    for name in STOP_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is not None and signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _on_stop_signal)


@contextlib.contextmanager
def stop_signals():
    """SIGTERM and SIGHUP handled as Ctrl-C for the duration (the previous handlers restored after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    sigs = [getattr(signal, n) for n in STOP_SIGNALS if hasattr(signal, n)]
    old = {s: signal.getsignal(s) for s in sigs}
    _stopped.clear()
    install_stop_handlers()
    hook, sys.unraisablehook = sys.unraisablehook, _raise_again(sys.unraisablehook)
    try:
        yield
    finally:
        sys.unraisablehook = hook
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


def stop_status(exc: BaseException) -> tuple[int, str]:
    """Exit status and word for a command stopped by ``exc``: 130 and "interrupted" for Ctrl-C,
    128 + the signal and "stopped by SIGTERM" for a signal of :data:`STOP_SIGNALS`."""
    signum = exc.signum if isinstance(exc, Stopped) else _stopped[0] if _stopped else None
    if signum is not None:  # (Ray's wait turns the handler's exception into a plain KeyboardInterrupt)
        return 128 + signum, f"stopped by {signal.Signals(signum).name}"
    return EXIT_INTERRUPTED, "interrupted"


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise ConfigError(f"{self.prog}: {message}")


def _ascii_int(text: str) -> int:
    """``int(text)`` for ASCII digits only (``int`` itself takes "١٢" and "1_000")."""
    import re

    if not re.fullmatch(r"\s*[-+]?[0-9]+\s*", text, re.ASCII):
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}")
    return int(text)


def int_arg(text: str) -> int:
    """An argparse type: an integer written in ASCII digits."""
    return _ascii_int(text)


def seed_arg(text: str) -> int:
    value = _ascii_int(text)
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2^63), got {value}")
    return value


def check_arguments(args) -> None:
    """Refuse what argparse lets through: an empty value (``--rrd ''`` would silently mean "no
    recording"), ``--address`` without ``--executor ray``."""
    for name, value in vars(args).items():
        if isinstance(value, str) and not value.strip() and name not in ("command",):
            flag = name if name == "scene" else "--" + name.replace("_", "-")
            raise ConfigError(f"{flag} needs a value, got an empty one")
    if getattr(args, "address", None) is not None and getattr(args, "executor", None) != "ray":
        raise ConfigError("--address names a Ray cluster: it takes --executor ray")


def _once(name: str, seen: dict, item: str, what: str) -> None:
    """Refuse a second ``what`` for ``name`` (the last one would win silently)."""
    if name in seen:
        raise ConfigError(f"{what} {name} is given twice ({seen[name]}, {item}); give it once")
    seen[name] = item


def parse_overrides(args, scene) -> dict:
    from pneumanip.params.config import get_path
    from pneumanip.params.units import parse_assignment

    out = {}
    if getattr(args, "params", None):
        try:
            with open(args.params, "rb") as f:
                data = f.read(MAX_PARAMS_BYTES + 1)
            if len(data) > MAX_PARAMS_BYTES:
                raise ConfigError(f"--params {args.params}: larger than {MAX_PARAMS_BYTES >> 20} MiB; a parameter "
                                  "file holds PATH: VALUE pairs")
            loaded = json.loads(data)
        except OSError as exc:
            raise ConfigError(f"--params {args.params}: cannot read a JSON object ({exc.strerror or exc})") from None
        except RecursionError:
            raise ConfigError(f"--params {args.params}: nested too deeply to be a file of PATH: VALUE") from None
        except ValueError as exc:  # JSON, UTF-8, or an integer of more than 4300 digits
            raise ConfigError(f"--params {args.params}: cannot read a JSON object ({str(exc)[:120]})") from None
        params = loaded.get("parameters", loaded) if isinstance(loaded, dict) else loaded
        if not isinstance(params, dict):
            raise ConfigError(f"--params {args.params}: expected a JSON object of PATH: VALUE, got a "
                              f"{type(params).__name__}")
        args.params_content = params  # for a results file's header
        out.update(params)
    cfg = scene.tree()
    seen: dict = {}
    for item in args.set:
        path, text = parse_assignment(item, what="--set")
        _once(path, seen, item, "--set")
        get_path(cfg, path)  # unknown paths: the closest names
        out[path] = text  # parsed with units, and validated, by the parameter tree
    # validate now, before anything runs or is written
    scene.configure(out)
    return out


def positions(items, scene, what) -> dict:
    from pneumanip.params.units import axis_dimension, parse_assignment, parse_value

    out, seen = {}, {}
    for item in items:
        name, text = parse_assignment(item, what=what)
        axis = scene.axis(name)
        _once(name, seen, item, what)
        out[name] = parse_value(text, what=f"{what} {name}", dimension=axis_dimension(axis.unit))
    scene.check_positions(out, what.lstrip("-"))
    return out


def parse_duration(args):
    from pneumanip.params.units import parse_value

    if args.duration is None:
        return None
    d = parse_value(args.duration, what="--duration", dimension="time")
    if d <= 0:
        raise ConfigError(f"--duration must be positive, got {args.duration!r}")
    if d > 3600:
        raise ConfigError(f"--duration must be at most 3600 s, got {args.duration!r}")
    return d


LONG_S = 600.0
"""Work estimated to take longer than this is announced, with its estimate, before it starts."""


def duration_text(seconds: float) -> str:
    """``"3 h 20 min"``, ``"12 min"``, ``"40 s"``."""
    if seconds >= 86400 * 2:
        return f"{seconds / 86400:.1f} days"
    if seconds >= 3600:
        return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60)} min"
    if seconds >= 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds:.0f} s"


def announce(seconds: float, what: str, how: str) -> None:
    """Say on stderr, before it starts, that ``what`` will take about ``seconds`` (if that is long)."""
    if seconds >= LONG_S:
        print(f"pneumanip: {what} will take about {duration_text(seconds)} here ({how}); Ctrl-C stops it, "
              "keeping what finished", file=sys.stderr, flush=True)


class Progress:
    def __init__(self, enabled: bool, label: str):
        self.enabled, self.label, self.t0 = enabled and sys.stderr.isatty(), label, time.perf_counter()

    def __call__(self, frac: float, extra: str = "") -> None:
        if self.enabled:
            n = int(30 * frac)
            el = time.perf_counter() - self.t0
            eta = f" ETA {duration_text(el * (1 - frac) / frac)}" if 0 < frac < 1 and el > 1 else ""
            sys.stderr.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}% {extra}{eta}  ")
            sys.stderr.flush()

    def done(self):
        if self.enabled:
            sys.stderr.write("\n")


def fmt(value, unit):
    if value is None:
        return "-"
    if unit == "m":
        return f"{value * 1e3:.3f} mm"
    return f"{math.degrees(value):.3f} deg"


def command_line(args) -> str:
    """The command as typed (quoted where needed)."""
    import shlex

    return shlex.join(["pneumanip", *args.argv])


def provenance(args) -> list[str]:
    """How a results file was made: the command line and the versions, for its header."""
    import shlex

    import mujoco

    from pneumanip import __version__

    return [f"made by: pneumanip {shlex.join(args.argv)}",
            f"pneumanip {__version__}, MuJoCo {mujoco.__version__}, seed {getattr(args, 'seed', None)}"]


