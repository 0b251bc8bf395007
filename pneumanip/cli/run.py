"""``pneumanip run``."""

import json
import os
import sys

from pneumanip.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    NamedOutput,
    Progress,
    check_distinct,
    check_writable,
    fmt,
    parse_duration,
    parse_overrides,
    positions,
    provenance,
    stop_status,
)
from pneumanip.errors import ConfigError


def _viewer(args):
    """The live viewer ``--viewer`` asks for (checked, before anything runs, that it can open), or None."""
    if args.speed is not None and not args.viewer:
        raise ConfigError(f"--speed {args.speed} paces the live viewer: it takes --viewer")
    if not args.viewer:
        return None
    from pneumanip.episode.live import LiveViewer, check_display, check_speed

    speed = check_speed(1.0 if args.speed is None else args.speed)
    check_display()
    return LiveViewer(speed)


def _from_header(header, scene, duration, starts, overrides, path):
    """The duration and starts of a replay: what the command line gives, else what the commands file says it was
    made for (its start's chamber pressures with it), else the scene's."""
    told = [f"from {a} = {x:g}" for a, x in header.starts.items() if a not in starts]
    try:
        for axis, x in header.starts.items():
            if axis not in starts:
                scene.axis(axis)
                starts[axis] = x
                if axis in header.initial_gauge_pa:
                    overrides.setdefault(f"drives.{scene.axis(axis).drive}.initial_gauge_pa",
                                         header.initial_gauge_pa[axis])
        scene.check_positions(starts, "start")
    except ConfigError as exc:
        raise ConfigError(f"--commands {path}: its header's start: {exc}") from None
    if duration is None and header.duration_s is not None:
        duration = header.duration_s
        told.append(f"for {duration:g} s")
    if told:
        print(f"pneumanip: replaying {path} {' '.join(told)}, as its header says (--start, --duration set "
              "otherwise)", file=sys.stderr)
    return duration, starts


def cmd_run(args) -> int:
    from pneumanip.episode.loop import run
    from pneumanip.scenes import get_scene

    scene = get_scene(args.scene)
    if args.commands:
        if args.controller not in (None, "replay"):
            raise ConfigError(f"--commands replays valve commands: it takes --controller replay, "
                              f"not {args.controller!r}")
        args.controller = "replay"
        args.set.append(f"replay.commands={args.commands}")
    overrides = parse_overrides(args, scene)
    starts = positions(args.start, scene, "--start")
    targets = positions(args.target, scene, "--target")
    duration = parse_duration(args)
    scene.check_controller(args.controller)
    if args.controller == "replay":  # the file is read, and refused, before anything runs, up to the run's end
        from pneumanip.controllers.replay import read_commands, read_header

        path = scene.configure(overrides)["replay"].commands
        if not path:
            raise ConfigError("controller 'replay' needs a commands file: --commands FILE.csv")
        duration, starts = _from_header(read_header(path), scene, duration, starts, overrides, path)
        overrides.setdefault("replay.until_s", duration or scene.duration_s)
        read_commands(path, {a.name: a for a in scene.axes}, scene.configure(overrides)["replay"].until_s)
    viewer = _viewer(args)
    recorder = None
    check_distinct({"--rrd": args.rrd, "--trace": args.trace})
    if args.rrd:
        check_writable(args.rrd, "--rrd")
    if args.trace:
        check_writable(args.trace, "--trace")
    if args.rrd or args.spawn:
        os.environ.setdefault("RUST_LOG", "off")  # rerun's own log lines (a failed write) would follow our one
        from pneumanip.recording import RerunRecorder  # line saying the same; set RUST_LOG to see them

        recorder = NamedOutput(RerunRecorder(args.rrd, spawn=args.spawn), f"--rrd {args.rrd}", args.rrd)
    if args.trace:
        from pneumanip.episode.trace import Recorders, TraceWriter

        trace = NamedOutput(TraceWriter(args.trace, provenance=provenance(args)), f"--trace {args.trace}", args.trace)
        recorder = Recorders(recorder, trace)
    progress = Progress(not args.no_progress and (duration or scene.duration_s) > 1.0, args.scene)
    try:
        result = run(scene, duration_s=duration, starts=starts, targets=targets, controller=args.controller,
                     seed=args.seed, overrides=overrides, recorder=recorder,
                     progress=progress if progress.enabled else None, trajectory=False,
                     watch=viewer)
    except KeyboardInterrupt as exc:
        progress.done()
        code, word = stop_status(exc)
        kept = [f for f in (args.rrd, args.trace) if f]
        where = f"; kept {', '.join(kept)}" if kept else ""
        print(f"pneumanip: {word}{where}", file=sys.stderr)
        return code
    finally:
        if viewer is not None:
            viewer.close()
    progress.done()
    summary = result.summary()
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"scene {result.scene}  controller {result.controller}  seed {result.seed}  "
              f"{result.duration_s:.3f} s simulated in {result.wall_s:.3f} s ({result.realtime_factor:.0f}x real time)")
        print(f"{'axis':6s} {'target':>12s} {'final':>12s} {'ss error':>12s} {'settling':>9s} {'overshoot':>12s}")
        for a in result.axes:
            m = summary["axes"][a.name]
            st = "-" if m["settling_time_s"] is None else f"{m['settling_time_s']:.3f} s"
            print(f"{a.name:6s} {fmt(m['target'], a.unit):>12s} {fmt(m['final'], a.unit):>12s} "
                  f"{fmt(m['steady_state_error'], a.unit):>12s} {st:>9s} {fmt(m['overshoot'], a.unit):>12s}")
        print(f"air used: {summary['air_consumption_nl']:.2f} normal litres (DIN 1343)")
        if args.rrd:
            print(f"recording: {args.rrd}")
    if result.stopped_early:
        print(f"pneumanip: the viewer's window was closed at {result.duration_s:.3f} s of "
              f"{duration or scene.duration_s:g} s; the metrics are those of what ran", file=sys.stderr)
    for w in summary["warnings"]:
        print(f"pneumanip: warning: {w}", file=sys.stderr)
    if result.error:
        print(f"pneumanip: simulation failed: {result.error}", file=sys.stderr)
        return EXIT_FAILED
    if result.output_error:
        print(f"pneumanip: {result.output_error}; the run went on without it, its metrics are above",
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK

