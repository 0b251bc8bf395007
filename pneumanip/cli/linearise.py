"""``pneumanip linearise``: an axis of a scene as a state-space model, ``A, B, C, D`` and the poles
(pneumanip/analysis/statespace.py)."""

import json

from pneumanip.cli.common import EXIT_OK, parse_overrides


def add_linearise_parser(sub) -> None:
    q = sub.add_parser("linearise", help="an axis linearised (MuJoCo + layer, finite differences): A, B, C, D, poles")
    q.add_argument("scene")
    q.add_argument("--axis", help="the axis (default: the scene's main axis)")
    q.add_argument("--at", action="append", default=[], metavar="AXIS=VALUE",
                   help="the operating point (default: the scene's start); any axis, repeat")
    q.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="override a parameter")
    q.add_argument("--params", metavar="FILE", help="a JSON file of PATH: VALUE overrides (from tune)")
    q.add_argument("--json", action="store_true", help="print exactly one JSON object")


def cmd_linearise(args) -> int:
    from pneumanip.analysis.statespace import as_json, assignments, describe, linearise_axis, operating_point
    from pneumanip.scenes import get_scene

    scene = get_scene(args.scene)
    axis = scene.axis(args.axis).name if args.axis is not None else scene.main_axis
    overrides = parse_overrides(args, scene)  # unknown paths, bad values: refused before anything is built
    at = operating_point(scene, assignments("linearise", "--at", args.at), what="--at")
    model = linearise_axis(scene, axis, at=at, set=overrides, what="--at")
    print(json.dumps(as_json(model)) if args.json else describe(model))
    return EXIT_OK
