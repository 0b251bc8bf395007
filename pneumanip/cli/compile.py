"""``pneumanip compile``: compile every built-in scene's kernels now, so that no later run waits for numba.

Each built-in scene runs two control periods under each of its controllers (but ``replay``, which
needs a file), one simulation and a batch of two: every compiled function a run calls is then
compiled, or found compiled, and its machine code kept in pneumanip's cache
(:mod:`pneumanip._native.objects`), which later processes load without importing numba. The wheel build
runs it for a generic CPU of the build machine's kind and ships the objects (``hatch_build.py``).
"""

import json
import sys
import time

from pneumanip.cli.common import EXIT_OK


def add_compile_parser(sub) -> None:
    c = sub.add_parser("compile", help="compile every scene's kernels now (a later run loads them without numba)")
    c.add_argument("--json", action="store_true", help="print exactly one JSON object")


def compile_all() -> dict:
    """Run every built-in scene briefly under each controller, one simulation and two; what was compiled or
    loaded, where, and how long it took."""
    from pneumanip._native import objects as _native
    from pneumanip.episode.loop import run
    from pneumanip.scenes import get_scene, scene_names

    start = time.perf_counter()
    runs = []
    for name in scene_names():
        scene = get_scene(name)
        for controller in scene.controllers:
            if controller == "replay":
                continue  # replays a file: the layer's loop is all it compiles, as every other run does
            for nsim in (1, 2):
                r = run(scene, controller=controller, nsim=nsim, duration_s=2 * scene.control_period_s)
                if r.error is not None:
                    raise RuntimeError(f"pneumanip compile: {name} under {controller}: {r.error}")
            runs.append(f"{name}/{controller}")
    objects = sorted((_native.cache_dir() / "native").glob("*.o"))
    return {"runs": runs, "loaded": sorted(_native.loaded), "numba": "numba" in sys.modules,
            "cache": str(_native.cache_dir() / "native"), "objects": len(objects),
            "seconds": round(time.perf_counter() - start, 2)}


def cmd_compile(args) -> int:
    info = compile_all()
    if args.json:
        print(json.dumps(info))
        return EXIT_OK
    how = "compiled by numba" if info["numba"] else "every kernel loaded, none compiled"
    print(f"{len(info['runs'])} scene-controller pairs in {info['seconds']} s ({how}); "
          f"{info['objects']} objects in {info['cache']}")
    return EXIT_OK
