"""The ``pneumanip`` command: list scenes, run one headless, sweep it, tune it, linearise an axis, plot a run or
a sweep, compile the kernels ahead.

Exit status: 0 success; 2 bad usage or input (one line on stderr, no
traceback, nothing written); 1 the simulation failed (diverged, or a MuJoCo
warning invalidated it), with a message saying what and when; 130 interrupted
(Ctrl-C), 143 and 129 stopped by SIGTERM and SIGHUP, handled alike.
"""
import argparse
import os
import platform
import sys

from pneumanip.cli import plot
from pneumanip.cli.common import (
    EXIT_FAILED,
    EXIT_PIPE,
    EXIT_USAGE,
    GuardedStdout,
    OutputFile,
    Parser,
    StdoutError,
    check_arguments,
    finish,
    int_arg,
    seed_arg,
    stop_signals,
    stop_status,
)
from pneumanip.cli.compile import add_compile_parser, cmd_compile
from pneumanip.cli.identify import cmd_excite, cmd_identify
from pneumanip.cli.limit import add_limit_parser, cmd_limit
from pneumanip.cli.linearise import add_linearise_parser, cmd_linearise
from pneumanip.cli.run import cmd_run
from pneumanip.cli.scenes import add_scenes_parser, cmd_scenes
from pneumanip.cli.sensitivity import cmd_sensitivity
from pneumanip.cli.sweep import cmd_sweep, cmd_tune
from pneumanip.errors import ConfigError, OutputError, PneumanipError


class _Version(Exception):
    """Raised by ``--version`` once it printed the version: the command ends there with status 0."""


class _VersionAction(argparse.Action):
    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        from pneumanip import __version__

        try:
            version = metadata.version("pneumanip")
        except metadata.PackageNotFoundError:  # a source tree on the path, not installed
            version = __version__
        print(f"pneumanip {version}")
        raise _Version


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="pneumanip", description="Servo-pneumatic manipulators on MuJoCo.")
    p.add_argument("--version", action=_VersionAction)
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    add_scenes_parser(sub)

    def common(q):
        q.add_argument("scene")
        q.add_argument("--controller")
        q.add_argument("--seed", type=seed_arg, default=0)
        q.add_argument("--duration", help="simulated time, e.g. 2 or 1500ms")
        q.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="override a parameter")
        q.add_argument("--params", metavar="FILE", help="a JSON file of PATH: VALUE overrides (from tune)")
        q.add_argument("--start", action="append", default=[], metavar="AXIS=VALUE")
        q.add_argument("--target", action="append", default=[], metavar="AXIS=VALUE")
        q.add_argument("--json", action="store_true", help="print exactly one JSON object")
        q.add_argument("--no-progress", action="store_true")

    r = sub.add_parser("run", help="run a scene headless and print its metrics")
    common(r)
    r.add_argument("--rrd", action=OutputFile, metavar="FILE", help="write a rerun recording")
    r.add_argument("--spawn", action="store_true", help="open a rerun viewer")
    r.add_argument("--trace", action=OutputFile, metavar="FILE.csv",
                   help="write the trajectory, one row per control period")
    r.add_argument("--commands", metavar="FILE.csv", help="valve commands to replay (--controller replay)")
    r.add_argument("--viewer", action="store_true", help="watch it in MuJoCo's viewer (space pauses)")
    r.add_argument("--speed", metavar="X", help="with --viewer: simulated time at X times real time (default 1)")

    s = sub.add_parser("sweep", help="Monte Carlo sweep of a scene")
    common(s)
    s.add_argument("--n", type=int_arg, required=True)
    s.add_argument("--vary", action="append", default=[], metavar="PATH=DIST")
    s.add_argument("--out", action=OutputFile, metavar="FILE",
                   help="JSON lines of every run, written as runs finish (FILE.parquet: "
                        "also Parquet, at the end, from FILE.jsonl beside it)")
    s.add_argument("--resume", action="store_true", help="run only the runs missing from --out")
    s.add_argument("--chunk", type=int_arg, default=64, help="simulations stepped together")
    s.add_argument("--executor", choices=("local", "ray"), default="local")
    s.add_argument("--address", help="Ray cluster address (with --executor ray)")

    e = sub.add_parser("sensitivity", help="what each uncertain assumption of the drive model does to the result")
    common(e)

    x = sub.add_parser("excite", help="write an identification run's excitation (valve commands)")
    x.add_argument("scene")
    x.add_argument("--axis", help="the axis to excite (default: the scene's main axis)")
    x.add_argument("--out", action=OutputFile, default="commands.csv", metavar="FILE.csv")
    x.add_argument("--scale", type=float, default=1.0, help="stretch every segment in time")
    x.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="the plant it is checked on")
    x.add_argument("--params", metavar="FILE")
    x.add_argument("--seed", type=seed_arg, default=0)
    x.add_argument("--json", action="store_true")

    i = sub.add_parser("identify", help="fit a drive's parameters to a recorded move (a --trace CSV)")
    i.add_argument("scene")
    i.add_argument("--data", required=True, metavar="FILE.csv")
    i.add_argument("--commands", metavar="FILE.csv",
                   help="the valve commands the rig was sent (default: the record's sampled command column)")
    i.add_argument("--axis")
    i.add_argument("--fit", action="append", default=[], metavar="PATH", help="a parameter to fit (repeat)")
    i.add_argument("--balanced", choices=("auto", "always", "off"), default="auto",
                   help="a second search with the channels weighted alike: where the first ends above the sensors' "
                        "noise (auto), always, or off")
    i.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
    i.add_argument("--params", metavar="FILE")
    i.add_argument("--out", action=OutputFile, metavar="FILE.json", help="the fitted parameters, for --params")
    i.add_argument("--plot", action=OutputFile, metavar="FILE.png")
    i.add_argument("--rrd", action=OutputFile, metavar="FILE.rrd")
    i.add_argument("--seed", type=seed_arg, default=0)
    i.add_argument("--json", action="store_true")
    i.add_argument("--no-progress", action="store_true")

    add_limit_parser(sub)
    add_linearise_parser(sub)
    add_compile_parser(sub)

    t = sub.add_parser("tune", help="experimental optimisation of a controller on the simulator")
    t.add_argument("scene")
    t.add_argument("--controller", required=True)
    t.add_argument("--budget", type=int_arg, default=200)
    t.add_argument("--robust", type=int_arg, default=8)
    t.add_argument("--seed", type=seed_arg, default=0)
    t.add_argument("--duration")
    t.add_argument("--band", help="settling and steady-state band, e.g. 0.05mm (default: the axis')")
    t.add_argument("--out", action=OutputFile, metavar="FILE", help="write the best parameters (JSON, for --params)")
    t.add_argument("--json", action="store_true")
    t.add_argument("--no-progress", action="store_true")

    plot.add_parser(sub)
    return p


def main(argv=None) -> int:
    """Entry point of the ``pneumanip`` console script."""
    if argv is None:  # the command owns its process: no OpenGL binding for MuJoCo's offscreen renderer, which no
        # command uses (importing mujoco loads glfw for it, 60-100 ms of a 0.6 s run; the live viewer loads its
        # own); a MUJOCO_GL the user set is kept
        os.environ.setdefault("MUJOCO_GL", "disable")
    stdout, sys.stdout = sys.stdout, GuardedStdout(sys.stdout)
    try:
        code = _main(argv)
    finally:
        sys.stdout = stdout
    return finish(code, console=argv is None)


# the values importing mujoco accepts for MUJOCO_GL (mujoco/rendering/classic/gl_context.py; any other raises there)
_MUJOCO_GL = {"disable", "disabled", "off", "false", "0", "enable", "enabled", "on", "true", "1", "glfw", "",
              *{"Linux": ("glx", "egl", "osmesa"), "Windows": ("wgl",), "Darwin": ("cgl",)}.get(platform.system(), ())}


def _check_mujoco_gl() -> None:
    value = os.environ.get("MUJOCO_GL")
    if value is not None and value.lower().strip() not in _MUJOCO_GL:
        allowed = ", ".join(sorted(_MUJOCO_GL - {""}))
        raise ConfigError(f"MUJOCO_GL={value!r} is not one MuJoCo accepts (allowed: {allowed}; unset, pneumanip "
                          "disables MuJoCo's offscreen renderer, which no command uses)")


def _main(argv) -> int:
    try:
        with stop_signals():  # SIGTERM and SIGHUP handled as Ctrl-C
            _check_mujoco_gl()
            argv = list(sys.argv[1:] if argv is None else argv)
            args = build_parser().parse_args(argv)
            args.argv = argv
            check_arguments(args)
            return {"scenes": cmd_scenes, "compile": cmd_compile, "run": cmd_run, "sweep": cmd_sweep, "tune": cmd_tune,
                    "sensitivity": cmd_sensitivity, "excite": cmd_excite, "identify": cmd_identify,
                    "limit": cmd_limit, "linearise": cmd_linearise,
                    "plot": plot.cmd_plot}[args.command](args)
    except _Version:
        return 0
    except ConfigError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(msg if msg.startswith("pneumanip") else f"pneumanip: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except OutputError as exc:  # an output that cannot be written (disk full, a size limit, a device)
        print(f"pneumanip: {str(exc).splitlines()[0]}", file=sys.stderr)
        return EXIT_FAILED
    except PneumanipError as exc:  # a simulation that failed outside a run's own reporting
        print(f"pneumanip: simulation failed: {str(exc).splitlines()[0]}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt as exc:
        code, word = stop_status(exc)
        print(f"pneumanip: {word}", file=sys.stderr)
        return code
    except BrokenPipeError:  # stdout closed by its reader (`pneumanip scenes | head -0`): quiet, as cat is
        return EXIT_PIPE
    except StdoutError as exc:
        print(f"pneumanip: cannot write to stdout ({exc.strerror})", file=sys.stderr)
        return EXIT_FAILED
    except OSError as exc:  # any other failure of the system: one line
        where = f" {exc.filename}" if exc.filename else ""
        print(f"pneumanip: cannot write{where} ({exc.strerror or exc})", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
