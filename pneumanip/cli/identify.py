"""``pneumanip excite`` and ``pneumanip identify``: an identification run for a real axis."""

import json
import math
import os
import sys

from pneumanip.cli.common import EXIT_OK, check_distinct, check_writable, parse_overrides, provenance
from pneumanip.errors import ConfigError


def cmd_excite(args) -> int:
    from pneumanip.identification.excitation import check, excitation
    from pneumanip.identification.fit import default_fit
    from pneumanip.scenes import get_scene

    scene = get_scene(args.scene)
    axis = args.axis or scene.main_axis
    scene.axis(axis)
    if not 0.25 <= args.scale <= 4.0:
        raise ConfigError(f"--scale must be in [0.25, 4], got {args.scale:g}")
    overrides = parse_overrides(args, scene)
    check_writable(args.out, "--out")
    exc = excitation(scene, axis, scale_s=args.scale, overrides=overrides)
    tmp = f"{args.out}.tmp{os.getpid()}"
    exc.write(tmp, provenance(args))
    try:
        fit = [p for p in default_fit(scene, axis) if p != "payload_kg" or "payload_kg" in scene.per_sim_paths]
        rep = check(scene, exc, tmp, fit, overrides=overrides)
    except BaseException:
        os.remove(tmp)
        raise
    os.replace(tmp, args.out)
    print(f"wrote {args.out}: {len(exc.t)} commands, {exc.duration_s:g} s, from {axis} = {exc.start:g} "
          f"({scene.axis(axis).unit}); replayed on the nominal plant and every default fit parameter at x0.5 "
          f"and x1.5 ({rep['runs']} runs): {axis} stays in {rep['min']:.4g} .. {rep['max']:.4g}, inside "
          f"[{rep['lo']:.4g}, {rep['hi']:.4g}]", file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps({"out": args.out, "axis": axis, "start": exc.start, "duration_s": exc.duration_s,
                          "commands": int(len(exc.t)), "check": rep}))
    return EXIT_OK


def cmd_identify(args) -> int:
    import numpy as np

    from pneumanip.identification.fit import ABOVE_NOISE, BLOCKS, identify
    from pneumanip.identification.record import read_data
    from pneumanip.scenes import get_scene

    scene = get_scene(args.scene)
    overrides = parse_overrides(args, scene)
    data = read_data(args.data, scene, args.axis)
    check_distinct({"--out": args.out, "--plot": args.plot, "--rrd": args.rrd},
                   inputs={"--data": args.data, "--commands": args.commands})
    for what, path in (("--out", args.out), ("--plot", args.plot), ("--rrd", args.rrd)):
        if path:
            check_writable(path, what)
    if args.plot:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise ConfigError("--plot needs matplotlib: pip install 'pneumanip[plot]'") from None
    if args.commands:
        from pneumanip.controllers.replay import read_commands

        read_commands(args.commands, {a.name: a for a in scene.axes})  # one line on a bad file, before the fit
    else:
        dt = float(np.median(np.diff(data.t))) if data.t.size > 1 else 0.0
        if dt > 1.5 * scene.control_period_s:
            print(f"pneumanip: warning: --data {args.data} is sampled every {dt * 1e3:.3g} ms, coarser than the "
                  f"{scene.control_period_s * 1e3:g} ms control period: its command changes are replayed at the "
                  "sample instants; give the commands the rig was sent with --commands", file=sys.stderr)
    fit = identify(scene, data, args.fit or None, overrides=overrides, commands=args.commands,
                   balanced=args.balanced)
    out = fit.as_dict()
    if args.out:
        # the plant the fit started from (--set, --params) and what the record determined; what it does not
        # determine (unseen, at a bound, an error above 10 %) keeps the starting value
        doc = {"parameters": {**{p: v for p, v in overrides.items() if isinstance(v, (int, float, str, list))},
                              **{p: out["params"][p]["value"] for p in fit.paths
                                 if out["params"][p]["std"] is not None and p not in fit.undetermined}},
               "report": out, "made_by": provenance(args)}
        tmp = f"{args.out}.tmp{os.getpid()}"
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=1)
        os.replace(tmp, args.out)
    if args.plot:
        from pneumanip.identification.plot import plot_fit

        plot_fit(fit, data, args.plot)
    if args.rrd:
        from pneumanip.identification.plot import record_fit

        record_fit(fit, data, args.rrd)
    if args.json:
        print(json.dumps(out))
        return EXIT_OK
    print(f"scene {fit.scene}  axis {fit.axis}  {fit.n_samples} samples  {fit.evaluations} simulations  "
          f"{fit.wall_s:.1f} s")
    print(f"{'parameter':45s} {'value':>12s} {'std':>10s} {'initial':>12s}")
    for p, v, s, i in zip(fit.paths, fit.value, fit.std, fit.initial, strict=True):
        sd = f"{s:10.2g}" if math.isfinite(s) else f"{'unseen' if p in fit.unseen else 'at bound':>10s}"
        print(f"{p:45s} {v:12.5g} {sd} {i:12.5g}")
    rp = "-" if fit.rms_pressure_pa is None else f"{fit.rms_pressure_pa / 1e3:.2f} kPa"
    print(f"residual RMS: position {fit.rms_position_m * 1e3:.3f} mm (initial model "
          f"{fit.rms_position_initial_m * 1e3:.3f} mm), pressures {rp}")
    if fit.rms_flow_lpm is not None or fit.rms_supply_pa is not None:
        rf = "-" if fit.rms_flow_lpm is None else f"{fit.rms_flow_lpm:.2f} l/min"
        rs = "-" if fit.rms_supply_pa is None else f"{fit.rms_supply_pa / 1e3:.2f} kPa"
        print(f"residual RMS: flows in line A {rf}, supply {rs}")
    if fit.searches > 1:
        kept = "kept: its cost is the smaller" if fit.balanced else "not kept: the first costs less"
        print(f"residual RMS above {ABOVE_NOISE:g} sensor standard deviations after the first search: a second, "
              f"balanced search ({kept})")
    print(f"residual RMS in the sensors' standard deviations: {fit.rms_sigmas:.3g}")
    print(f"standard errors widened over the residuals' correlation length: {fit.correlation_samples} samples")
    if fit.model_error:
        print(f"the model cannot fit the record (above {ABOVE_NOISE:g} sensor standard deviations): the errors of "
              f"{', '.join(fit.model_error)} are the spread of fits to the record with one of its {BLOCKS} blocks "
              "left out, larger than the residuals' own")
    for a, b in fit.unidentifiable:
        print(f"cannot tell apart (correlation > 0.95): {a} and {b}")
    for p in fit.undetermined:
        why = "the record does not see it" if p in fit.unseen else "at a bound" if p in fit.at_bound else \
            "its error is above 10 %"
        print(f"not determined by the record: {p} ({why}; not written to --out)")
    for p, side in fit.at_bound.items():
        print(f"at its {side} bound: {p} (a limit, not an estimate)")
    if args.out:
        print(f"parameters: {args.out} (use: --params {args.out})")
    return EXIT_OK
