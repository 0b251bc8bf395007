"""``pneumanip limit``: the minimum-time open-loop valve sequence of a move (pneumanip/analysis/fastest.py)."""

import json

from pneumanip.cli.common import EXIT_OK, parse_duration, parse_overrides, positions, seed_arg
from pneumanip.errors import ConfigError


def add_limit_parser(sub) -> None:
    q = sub.add_parser("limit", help="the fastest open-loop valve sequence of a move: the floor for controllers")
    q.add_argument("scene")
    q.add_argument("--start", action="append", default=[], metavar="AXIS=VALUE", help="the main axis' start")
    q.add_argument("--target", action="append", default=[], metavar="AXIS=VALUE", help="the main axis' target")
    q.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="the plant")
    q.add_argument("--params", metavar="FILE")
    q.add_argument("--seed", type=seed_arg, default=0)
    q.add_argument("--duration", help="horizon of each candidate (default 0.6 s + 1.5 s sqrt(distance/m))")
    q.add_argument("--budget", type=int, default=20, help="refinement steps after the global search")
    q.add_argument("--json", action="store_true", help="print exactly one JSON object")


def cmd_limit(args) -> int:
    from pneumanip.analysis.fastest import find_limit
    from pneumanip.scenes import get_scene

    scene = get_scene(args.scene)
    overrides = parse_overrides(args, scene)
    main = scene.main_axis
    starts = positions(args.start, scene, "--start")
    targets = positions(args.target, scene, "--target")
    for what, given in (("--start", starts), ("--target", targets)):
        other = sorted(set(given) - {main})
        if other:
            raise ConfigError(f"limit: {what} takes only the main axis {main!r}, got {other[0]!r}")
    if args.budget < 0:
        raise ConfigError(f"--budget must be at least 0, got {args.budget}")
    s0, r0 = scene.default_task()
    start, target = float(starts.get(main, s0[main])), float(targets.get(main, r0[main]))
    lim = find_limit(scene, start, target, horizon_s=parse_duration(args), overrides=overrides, seed=args.seed,
                     refine=args.budget)
    unit = scene.axis(main).unit
    if args.json:
        print(json.dumps({"scene": scene.name, "axis": main, "unit": unit, **lim.__dict__}))
    else:
        print(lim.describe(unit))
    return EXIT_OK
