"""What a user needs to write ``--set``, ``--vary`` and a scene file's keys: a scene described.

:func:`describe` gives one JSON-ready dict: the scene's axes (joint, unit, range, band, sensor
resolutions), drives (actuator, cylinder, valve kind), controllers (the default marked; with the gains a
run would use on the main axis, where the controller designs them) and every leaf of its parameter tree
(:func:`pneumanip.params.config.leaf_items`) with its default as ``--set`` takes it (engineering units,
:func:`pneumanip.params.units.format_value`) and its meaning and source
(the owning dataclass's ``Attributes:``, or the scene's :attr:`~.Scene.parameter_docs`).
:func:`describe_text` is the same for a terminal.
"""

import dataclasses
import math

from pneumanip.params.config import field_docs, leaf_items
from pneumanip.params.units import BARE, field_dimension, format_value
from pneumanip.scenes.base import Scene

DOC_CHARS = 160
"""A parameter's meaning is cut to this many characters on a terminal (``--json`` gives it whole)."""


def valve_kind(valve) -> str:
    """A valve's kind as a scene file names it: ``proportional``, ``on-off`` (5/3) or ``on-off-2`` (5/2)."""
    if valve.kind == 0:
        return "proportional"
    return "on-off" if getattr(valve, "positions", 3) == 3 else "on-off-2"


def _axis_text(value: float, unit: str) -> str:
    return format_value(value, "length" if unit == "m" else "angle")


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    return value


def _scene_doc(scene: Scene, path: str) -> str:
    docs = scene.parameter_docs
    head = path.split(".")[0]
    return docs.get(path) or docs.get(head, "")


def parameters(scene: Scene, config: dict) -> list[dict]:
    """Every ``--set`` path of ``config`` (the scene's tree): its value (SI), as typed, and what it means."""
    main = scene.axis(scene.main_axis)
    out = []
    for path, value, owner in leaf_items(config):
        name = path.rsplit(".", 1)[-1]
        doc = ""
        if dataclasses.is_dataclass(owner):
            doc = field_docs(type(owner)).get(name, "") or _scene_doc(scene, path)
            default = {f.name: f.default for f in dataclasses.fields(owner)}.get(name, dataclasses.MISSING)
            if default is not dataclasses.MISSING and default != value:  # the text documents the class default
                doc = f"[this scene's value; {type(owner).__name__}'s default is {default!r}] {doc}"
        else:
            doc = _scene_doc(scene, path)
        dim = field_dimension(path)
        if path.startswith("encoder.") and main.unit == "rad" and dim == "length":  # a hinge's encoder: rad
            dim = BARE
            doc = f"(rad on this scene's hinge) {doc}"
        if isinstance(value, bool) or value is None or isinstance(value, str):
            text = "" if value is None else str(value).lower() if isinstance(value, bool) else value
        elif isinstance(value, (int, float)):
            text = format_value(float(value), dim) if dim != BARE else f"{value:.6g}"
        elif isinstance(value, tuple):
            text = "[" + ", ".join(format_value(float(v), dim) if dim != BARE else f"{v:.6g}" for v in value) + "]"
        else:
            text = repr(value)
        out.append({"path": path, "value": _jsonable(value), "text": text, "doc": doc})
    return out


def describe(scene: Scene) -> dict:
    """The scene as one JSON-ready dict (module docstring)."""
    from pneumanip.controllers import get_controller

    config = scene.tree()
    starts, targets = scene.default_task()
    axes = []
    for a in scene.axes:
        enc, ps = scene.sensors(config, a.name)
        axes.append({"name": a.name, "joint": a.joint, "drive": a.drive, "unit": a.unit, "range": [a.lo, a.hi],
                     "band": a.band, "encoder_resolution": enc.resolution_m,
                     "pressure_resolution_pa": ps.resolution_pa if ps is not None else None,
                     "start": starts.get(a.name), "target": targets.get(a.name),
                     "text": f"{a.name}: joint {a.joint}, {a.unit}, range {_axis_text(a.lo, a.unit)}.."
                             f"{_axis_text(a.hi, a.unit)}, band {_axis_text(a.band, a.unit)}, encoder "
                             f"{_axis_text(enc.resolution_m, a.unit)}"
                             + (f", pressure sensors {format_value(ps.resolution_pa, 'pressure', 3)}"
                                if ps is not None else "")})
    drives = []
    for d in config["drives"].values():
        c = d.cylinder
        drives.append({"name": d.name, "actuator": d.actuator, "bore_m": c.bore_m, "stroke_m": c.stroke_m,
                       "rod_m": c.rod_m, "count": c.count, "valve": valve_kind(d.valve),
                       "supply_gauge_pa": d.supply_gauge_pa,
                       "text": f"{d.name}: actuator {d.actuator}, {f'{c.count} x ' if c.count > 1 else ''}"
                               f"cylinder bore {format_value(c.bore_m, 'length')} stroke "
                               f"{format_value(c.stroke_m, 'length')} rod {format_value(c.rod_m, 'length')}, "
                               f"{valve_kind(d.valve)} valve, {format_value(d.supply_gauge_pa, 'pressure')} supply"})
    controllers = [{"name": n, "description": get_controller(n).description, "default": n == scene.default_controller}
                   for n in scene.controllers]
    plant = None
    for c in controllers:  # the gains a run would use on the main axis, as its start gives the plant
        spec = get_controller(c["name"])
        if spec.gains is not None and c["name"] in config:
            if plant is None:
                from pneumanip.controllers.plant import scene_plant

                plant = scene_plant(scene, config)
            c["gains"] = {k: float(v) for k, v in spec.gains(plant, config[c["name"]]).items()}
    path = getattr(scene, "path", None)
    return {
        "name": scene.name, "description": scene.description,
        "source": str(path) if path is not None else type(scene).__module__ + "." + type(scene).__qualname__,
        "duration_s": scene.duration_s, "main_axis": scene.main_axis,
        "axes": axes, "drives": drives, "controllers": controllers,
        "variations": dict(scene.variations), "parameters": parameters(scene, config),
    }


def describe_text(info: dict) -> str:
    """:func:`describe`'s dict for a terminal."""
    lines = [f"{info['name']}: {info['description']}", f"  from {info['source']}; {info['duration_s']:g} s runs", "",
             "axes (--start/--target AXIS=VALUE):"]
    for a in info["axes"]:
        task = ""
        if a["start"] is not None and a["target"] is not None:
            task = f"; task {_axis_text(a['start'], a['unit'])} -> {_axis_text(a['target'], a['unit'])}"
        lines.append(f"  {a['text']}{task}")
    lines += ["", "drives:"] + [f"  {d['text']}" for d in info["drives"]]
    lines += ["", "controllers (--controller):"]
    for c in info["controllers"]:
        lines.append(f"  {c['name']}{' (default)' if c['default'] else ''}: {c['description']}")
        if c.get("gains"):
            lines.append("    gains: " + ", ".join(f"{k} {v:.4g}" for k, v in c["gains"].items()))
    if info["variations"]:
        lines += ["", "a sweep's default variations (--vary PATH=DIST):"]
        lines += [f"  {p}={d}" for p, d in info["variations"].items()]
    lines += ["", "parameters (--set PATH=VALUE, a scene file's keys; default, then meaning and source):"]
    width = min(48, max(len(p["path"]) for p in info["parameters"]))
    for p in info["parameters"]:
        doc = p["doc"] if len(p["doc"]) <= DOC_CHARS else p["doc"][: DOC_CHARS - 3] + "..."
        lines.append(f"  {p['path']:{width}s} = {p['text']}" + (f"    {doc}" if doc else ""))
    return "\n".join(lines)


__all__ = ["describe", "describe_text", "parameters", "valve_kind"]
