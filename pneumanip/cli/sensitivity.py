"""``pneumanip sensitivity``: what each uncertain assumption does to a scene's result."""

import json

from pneumanip.cli.common import EXIT_OK, announce, fmt, parse_duration, parse_overrides, positions


def _cell(m: dict, key: str, unit: str) -> str:
    if m.get("failed"):
        return "failed"
    v = m[key]
    if key == "settling_time_s":
        return "never" if v is None else f"{v:.2f} s"
    if key == "air_consumption_nl":
        return f"{v:.2f} NL"
    return fmt(v, unit)


def _announce(args, scene, duration, overrides) -> None:
    """Say before it starts how long a long analysis will take: one run nominal and two per assumption, timed
    on a short first run."""
    from pneumanip.analysis.sensitivity import ASSUMPTIONS
    from pneumanip.cli.sweep import WORTH_MEASURING_SIM_S
    from pneumanip.sweep import runner as sw

    n = 1 + 2 * len(ASSUMPTIONS)
    if n * (duration or scene.duration_s) < WORTH_MEASURING_SIM_S:
        return
    seconds = sw.estimate_seconds(scene, [{"params": {}, "seed": args.seed}], controller=args.controller,
                                  duration_s=duration, overrides=overrides, batches=n)
    announce(seconds, f"this analysis of {n} runs of {duration or scene.duration_s:g} s",
             "measured on a first run")


def cmd_sensitivity(args) -> int:
    from pneumanip.analysis.sensitivity import sensitivity
    from pneumanip.scenes import get_scene

    scene = get_scene(args.scene)
    duration, overrides = parse_duration(args), parse_overrides(args, scene)
    starts, targets = positions(args.start, scene, "--start"), positions(args.target, scene, "--target")
    scene.check_controller(args.controller)
    _announce(args, scene, duration, overrides)
    res = sensitivity(scene, controller=args.controller, duration_s=duration, seed=args.seed, overrides=overrides,
                      starts=starts, targets=targets)
    if args.json:
        print(json.dumps(res))
        return EXIT_OK
    unit = res["unit"]
    n = res["nominal"]
    print(f"scene {res['scene']}  controller {res['controller']}  axis {res['axis']}  (low .. high end of each range)")
    print(f"{'nominal':46s} ss error {_cell(n, 'steady_state_error', unit):>11s}  settling "
          f"{_cell(n, 'settling_time_s', unit):>7s}  overshoot {_cell(n, 'overshoot', unit):>11s}  "
          f"air {_cell(n, 'air_consumption_nl', unit)}")
    for a in res["assumptions"]:
        if "skipped" in a:
            print(f"{a['label']:46s} skipped: {a['skipped']}")
            continue
        lo, hi = a["at_low"], a["at_high"]
        cells = [f"{_cell(lo, k, unit)} .. {_cell(hi, k, unit)}" for k in
                 ("steady_state_error", "settling_time_s", "overshoot", "air_consumption_nl")]
        print(f"{a['label']:46s} ss error {cells[0]:>26s}  settling {cells[1]:>16s}  overshoot {cells[2]:>26s}  "
              f"air {cells[3]}")
        print(f"{'':46s} range {a['low']} .. {a['high']}: {a['why']}")
    return EXIT_OK
