"""``pneumanip sweep`` and ``pneumanip tune``."""

import json
import math
import signal
import sys
import time

from pneumanip.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    Progress,
    Stopped,
    _once,
    announce,
    check_writable,
    command_line,
    fmt,
    install_stop_handlers,
    parse_duration,
    parse_overrides,
    stop_status,
    write_atomic,
)
from pneumanip.errors import ConfigError, OutputError


def cmd_sweep(args) -> int:
    from pneumanip.params.units import field_dimension, parse_assignment
    from pneumanip.scenes import get_scene
    from pneumanip.sweep import runner as sw

    scene = get_scene(args.scene)
    overrides = parse_overrides(args, scene)
    duration = parse_duration(args)
    if args.start or args.target:
        raise ConfigError("sweep: --start/--target are not supported; vary parameters with --vary")
    if args.chunk < 1:
        raise ConfigError(f"--chunk must be at least 1, got {args.chunk}")
    vary, seen = {}, {}
    for item in args.vary:
        path, text = parse_assignment(item, what="--vary")
        _once(path, seen, item, "--vary")
        if any(s.split("=", 1)[0].strip() == path for s in args.set):
            raise ConfigError(f"{path} is both --set and --vary; give one")
        vary[path] = sw.Distribution.parse(text, what=f"--vary {path}", dimension=field_dimension(path))
    if not args.vary:
        vary = {p: sw.Distribution.parse(d, dimension=field_dimension(p)) for p, d in scene.variations.items()}
    if scene.check_controller(args.controller) == "replay":  # its commands file read no further than the runs
        overrides.setdefault("replay.until_s", duration or scene.duration_s)
    runs = sw.plan(scene, args.n, vary, args.seed, overrides, controller=args.controller)
    if args.resume and not args.out:
        raise ConfigError("--resume needs --out (the file of finished runs)")
    args.parquet = None
    if args.out:
        args.out, args.parquet = out_paths(args.out, resume=args.resume)
    summary = sw.Summary(args.n)
    results_file = None
    if args.out:
        check_writable(args.out, "--out", regular=True)
        header = sw.make_header(scene, controller=args.controller, duration_s=duration, overrides=overrides,
                                seed=args.seed, n=args.n, vary=vary, runs=runs, command=command_line(args),
                                set=args.set, params=getattr(args, "params_content", None))
        results_file = sw.ResultsFile(args.out, header, scene, runs, resume=args.resume,
                                      on_record=lambda rec: summary.add([rec]))  # locked until closed
    try:
        return _sweep(args, scene, runs, summary, results_file, overrides, duration)
    finally:
        if results_file is not None:
            results_file.close(remove_if_empty=True)


JSON_SUFFIXES = ("", ".jsonl", ".json", ".ndjson")
"""What a sweep's ``--out`` may end in for JSON lines (no suffix: a device such as /dev/null)."""


def out_paths(out: str, *, resume: bool) -> tuple[str, str | None]:
    """``(JSON lines, Parquet or None)`` of ``--out``: ``runs.parquet`` is written at the end from ``runs.jsonl``
    beside it, which is appended as runs finish and read by ``--resume``."""
    import os
    from pathlib import Path

    suffix = Path(out).suffix.lower()
    if suffix == ".parquet":
        if os.path.lexists(out) and not resume:
            raise ConfigError(f"--out {out} exists; pass --resume to continue its sweep (from "
                              f"{Path(out).with_suffix('.jsonl')}), or choose another file")
        check_writable(out, "--out", regular=True)
        return str(Path(out).with_suffix(".jsonl")), out
    if suffix not in JSON_SUFFIXES:
        raise ConfigError(f"--out {out}: a sweep writes JSON lines (.jsonl, .json, .ndjson) or Parquet (.parquet, "
                          f"with the JSON lines beside it), got {suffix!r}")
    return out, None


def write_parquet(args) -> bool:
    """Write ``args.parquet`` from the finished JSON lines; False (said on stderr) if it could not be written."""
    from pneumanip.sweep.table import write_parquet as write

    try:
        write(args.parquet, args.out)
    except OSError as exc:
        print(f"pneumanip: cannot write --out {args.parquet} ({exc.strerror or exc}); the runs are in {args.out}",
              file=sys.stderr)
        return False
    return True


def _sweep(args, scene, runs, summary, results_file, overrides, duration) -> int:
    todo = runs.without(results_file.done) if results_file is not None else runs
    executor = None
    if args.executor == "ray":
        from pneumanip.sweep.cluster import ray_executor, shutdown

        try:
            executor = ray_executor(args.address)
        except SystemExit as exc:  # SIGTERM while ray.init ran: Ray's own handler exits with the signal
            shutdown()
            if exc.code == signal.SIGTERM:
                raise Stopped(signal.SIGTERM) from None
            raise
        install_stop_handlers()  # ray.init put its own SIGTERM handler in place of ours
    try:
        return _run_sweep(args, scene, todo, summary, results_file, overrides, duration, executor)
    finally:
        if executor is not None:
            shutdown()  # a local Ray instance and its workers end with the sweep, however it ends


WORTH_MEASURING_SIM_S = 1000.0
"""Sweeps of more simulated seconds than this are timed on a first batch before they start."""


def _announce_sweep(args, scene, todo, overrides, duration, executor) -> None:
    """Say before it starts how long a long sweep will take, measured on a short batch of its first runs."""
    from pneumanip.sweep import runner as sw

    sim_s = len(todo) * (duration or scene.duration_s)
    if sim_s < WORTH_MEASURING_SIM_S:
        return
    parallel = 1
    if executor is not None:
        import ray

        parallel = max(1, int(ray.cluster_resources().get("CPU", 1)))
    first = todo[: min(args.chunk, len(todo))]
    batches = -(-len(todo) // args.chunk)
    seconds = sw.estimate_seconds(scene, first, controller=args.controller, duration_s=duration,
                                  overrides=overrides, batches=batches, parallel=parallel)
    announce(seconds, f"this sweep of {len(todo):,} runs of {duration or scene.duration_s:g} s",
             f"{len(todo) / max(seconds, 1e-9):.1f} runs/s measured on a first batch; --resume continues")


def _run_sweep(args, scene, todo, summary, results_file, overrides, duration, executor) -> int:
    from pneumanip.sweep import runner as sw

    _announce_sweep(args, scene, todo, overrides, duration, executor)
    progress = Progress(not args.no_progress, f"sweep {args.scene}")
    t0 = time.perf_counter()
    count = [0]

    def show(done: float):
        el = time.perf_counter() - t0
        progress(done / max(1, len(todo)), f"{int(done)}/{len(todo)} runs, {done / max(el, 1e-9):.1f} runs/s")

    def on_result(k):
        count[0] += k
        show(count[0])

    try:
        sw.sweep(scene, todo, controller=args.controller, duration_s=duration, overrides=overrides,
                 out=results_file, chunk=args.chunk, on_result=on_result, executor=executor,
                 on_records=summary.add, keep=False,
                 on_partial=(lambda k: show(count[0] + k)) if progress.enabled else None)
    except KeyboardInterrupt as exc:
        progress.done()
        code, word = stop_status(exc)
        where = f"; finished runs kept in {args.out} (--resume continues)" if args.out else ""
        print(f"pneumanip: {word} after {count[0]} runs{where}", file=sys.stderr)
        return code
    except OutputError as exc:
        progress.done()
        print(f"pneumanip: {exc}; the runs written before it are kept (--resume continues once there is room)",
              file=sys.stderr)
        return EXIT_FAILED
    progress.done()
    wall = time.perf_counter() - t0
    parquet_ok = write_parquet(args) if args.parquet else True
    stats = summary.stats()  # from the runs in memory: the file may have been replaced meanwhile
    if args.json:
        print(json.dumps({"scene": scene.name, "n": args.n, "seed": args.seed, "runs": summary.count, "wall_s": wall,
                          **stats}))
    else:
        print(f"sweep {scene.name}: {args.n} runs ({len(todo)} run now) in {wall:.1f} s "
              f"({len(todo) / max(wall, 1e-9):.1f} runs/s), "
              f"{stats['failed']} failed, {stats['unsettled']} unsettled")
        for axis, metrics in stats["axes"].items():
            unit = scene.axis(axis).unit
            for metric, pct in metrics.items():
                def show(v, metric=metric, unit=unit):
                    if metric != "settling_time_s":
                        return fmt(v, unit)
                    return "-" if v is None else f"{v:.3f} s"

                vals = "  ".join(f"{k} {show(v)}" for k, v in pct.items())
                print(f"  {axis:5s} {metric:20s} {vals}")
        a = stats["air_consumption_nl"]
        print(f"  air used (normal litres): p50 {a['p50']:.2f}  p95 {a['p95']:.2f}  max {a['max']:.2f}"
              if a["p50"] is not None else "  air used: -")
    for w in stats["warnings"]:
        print(f"pneumanip: warning: {w}", file=sys.stderr)
    if results_file is not None and results_file.replaced():
        print(f"pneumanip: --out {args.out} was deleted or replaced during the sweep: the runs written to it are "
              "not at that path any more (the summary above is from memory)", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK if stats["failed"] == 0 and parquet_ok else EXIT_FAILED


def _finite(value):
    """``value`` with every NaN or infinity (a cost not computed: interrupted) as None: strict JSON."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _announce_tune(args, scene, duration) -> None:
    """Say before it starts how long a long search will take (its evaluations and the final report)."""
    from pneumanip.analysis.tuning import ROBUST_CHUNK, search_space
    from pneumanip.sweep import runner as sw

    search_space(scene, args.controller)  # an unknown controller is refused first
    if args.budget < 10 or args.robust < 1 or (args.budget + 2) * args.robust * (duration or scene.duration_s) \
            < WORTH_MEASURING_SIM_S:
        return
    vary = {p: sw.Distribution.parse(d) for p, d in scene.variations.items()}
    runs = sw.plan(scene, min(args.robust, ROBUST_CHUNK), vary, args.seed, controller=args.controller)
    batches = (args.budget + 2) * -(-args.robust // ROBUST_CHUNK)
    seconds = sw.estimate_seconds(scene, list(runs), controller=args.controller, duration_s=duration,
                                  overrides=None, batches=batches)
    announce(seconds, f"this search of {args.budget} evaluations of {args.robust} runs",
             "measured on a first batch; the best so far is kept in --out as it improves")


def cmd_tune(args) -> int:
    from pneumanip.analysis.tuning import check_band, tune
    from pneumanip.params.units import axis_dimension, parse_value
    from pneumanip.scenes import get_scene

    scene = get_scene(args.scene)
    duration = parse_duration(args)
    axis = scene.axes[0]  # the axis tune judges
    band = None if args.band is None else parse_value(args.band, what=f"--band (of axis {axis.name})",
                                                      dimension=axis_dimension(axis.unit))
    check_band(axis, band)  # before the time estimate: bad input is refused before anything is announced
    if args.out:
        check_writable(args.out, "--out", regular=True)
    _announce_tune(args, scene, duration)
    progress = Progress(not args.no_progress, f"tune {args.scene}")
    head = {"scene": scene.name, "controller": args.controller, "seed": args.seed, "command": command_line(args)}
    failed_write = []  # the first failed write of the best so far: said once, tried again at the end

    def save(out: dict) -> bool:
        try:
            write_atomic(args.out, json.dumps(_finite(out), indent=1) + "\n")
            return True
        except OSError as exc:
            if not failed_write:
                failed_write.append(exc)
                progress.done()
                print(f"pneumanip: warning: cannot write --out {args.out} ({exc.strerror or exc}); the search goes "
                      "on and its result will be printed", file=sys.stderr)
            return False

    def on_best(params: dict, cost: float, evaluations: int) -> None:
        if args.out:  # the best so far on disk as it improves (atomically: an older file is never truncated)
            save({**head, "complete": False, "cost": cost, "evaluations": evaluations, "parameters": params})

    try:
        res = tune(scene, args.controller, budget=args.budget, robust=args.robust, seed=args.seed,
                   duration_s=duration, band=band, on_best=on_best,
                   progress=lambda n, c: progress(min(1.0, n / args.budget), f"best {c:.3f}"))
    except KeyboardInterrupt as exc:
        progress.done()
        code, word = stop_status(exc)
        print(f"pneumanip: tune {word} before its first evaluation; nothing written", file=sys.stderr)
        return code
    progress.done()
    out = {**head, "complete": not res.interrupted, "cost": res.cost, "default_cost": res.default_cost,
           "evaluations": res.evaluations, "parameters": res.best, "interrupted": res.interrupted,
           "best": res.best_stats, "defaults": res.default_stats}
    written = save(out) if args.out else False
    sets = " ".join(f"--set {k}={v:.6g}" for k, v in res.best.items())
    if res.interrupted:
        code, word = stop_status(res.interruption)
        where = f"; written to {args.out}" if written else ""
        print(f"pneumanip: tune {word} after {res.evaluations} evaluations; best so far (cost {res.cost:.4f})"
              f"{where}: {sets}", file=sys.stderr)
        return code
    if args.json:
        print(json.dumps(_finite(out)))
    else:
        print(f"tuned {args.controller} on {scene.name}: cost {res.cost:.4f} (defaults {res.default_cost:.4f}), "
              f"{res.evaluations} evaluations of {args.robust} runs")
        for k, v in res.best.items():
            print(f"  --set {k}={v:.6g}")
        unit = scene.axes[0].unit
        print(f"over the {args.robust} Monte Carlo runs (band {fmt(res.best_stats['band'], unit)}):")
        for label, st in (("tuned", res.best_stats), ("defaults", res.default_stats)):
            e, t = st["steady_state_error"], st["settling_time_s"]
            settle = "-" if t["p50"] is None else f"p50 {t['p50']:.3f} s, max {t['max']:.3f} s"
            print(f"  {label:8s} ss error p50 {fmt(e['p50'], unit)}, max {fmt(e['max'], unit)}; "
                  f"settling {settle}; unsettled {st['unsettled']}")
        if written:
            print(f"written to {args.out}: pass it to run/sweep with --params {args.out}")
    if args.out and not written:
        exc = failed_write[0]
        print(f"pneumanip: cannot write --out {args.out} ({exc.strerror or exc}); the result is printed above",
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
