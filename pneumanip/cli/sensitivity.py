"""``pneumanip sensitivity``: what each uncertain assumption does to a scene's result."""

import json

from pneumanip.cli.common import EXIT_OK, fmt, parse_duration, parse_overrides, positions


def _cell(m: dict, key: str, unit: str) -> str:
    if m.get("failed"):
        return "failed"
    v = m[key]
    if key == "settling_time_s":
        return "never" if v is None else f"{v:.2f} s"
    if key == "air_consumption_nl":
        return f"{v:.2f} NL"
    return fmt(v, unit)


def cmd_sensitivity(args) -> int:
    from pneumanip.analysis.sensitivity import sensitivity
    from pneumanip.scenes import get_scene

    scene = get_scene(args.scene)
    res = sensitivity(scene, controller=args.controller, duration_s=parse_duration(args), seed=args.seed,
                      overrides=parse_overrides(args, scene), starts=positions(args.start, scene, "--start"),
                      targets=positions(args.target, scene, "--target"))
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
