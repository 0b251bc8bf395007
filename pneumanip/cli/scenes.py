"""``pneumanip scenes``: list the scenes, describe one (``--describe``), write one as a scene file (``--export``)."""

import json

from pneumanip.cli.common import EXIT_OK, check_writable, write_atomic
from pneumanip.errors import ConfigError


def add_scenes_parser(sub) -> None:
    s = sub.add_parser("scenes", help="list the scenes; describe one; write one as a scene file")
    what = s.add_mutually_exclusive_group()
    what.add_argument("--describe", metavar="NAME|FILE.toml",
                      help="its axes, drives, controllers and every --set path with its default and source")
    what.add_argument("--export", metavar="NAME", help="write a built-in scene as the scene file that runs the same")
    s.add_argument("-o", "--output", metavar="FILE.toml", help="with --export: the file (default: stdout)")
    s.add_argument("--json", action="store_true", help="print exactly one JSON object")


def cmd_scenes(args) -> int:
    from pneumanip.scenes import get_scene, scene_listing

    if args.output is not None and args.export is None:
        raise ConfigError("-o/--output names the file --export writes: it takes --export NAME")
    if args.describe is not None:
        from pneumanip.scenes.describe import describe, describe_text

        info = describe(get_scene(args.describe))
        print(json.dumps(info) if args.json else describe_text(info))
        return EXIT_OK
    if args.export is not None:
        from pneumanip.scenes.export import export_toml

        if args.output:
            check_writable(args.output, "-o")
        text = export_toml(get_scene(args.export))
        if args.output:
            write_atomic(args.output, text)
            if args.json:
                print(json.dumps({"scene": args.export, "file": args.output}))
        elif args.json:
            print(json.dumps({"scene": args.export, "toml": text}))
        else:
            print(text, end="")
        return EXIT_OK
    scenes = scene_listing()
    if args.json:
        print(json.dumps({"scenes": scenes}))
        return EXIT_OK
    for s in scenes:
        axes = ", ".join(f"{a['name']} [{a['unit']}]" for a in s["axes"])
        print(f"{s['name']:10s} {s['description']}\n{'':10s} axes: {axes}; controllers: {', '.join(s['controllers'])} "
              f"(default {s['default_controller']})")
    print("\npneumanip scenes --describe NAME: its axes, drives, controllers and every --set path")
    return EXIT_OK
