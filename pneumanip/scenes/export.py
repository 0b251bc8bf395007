"""A built-in scene written as the scene file (:mod:`pneumanip.scenes.file`) that runs the same.

:func:`export_toml` writes the scene's MJCF path (absolute: the package's own file), every drive
field, every axis with its sensors, the task and, under ``[set]``, each parameter whose default the
file's tree would not have. It then reads its own text back as a :class:`~.file.FileScene` and
checks what the runs see: the same drives, sensors and parameter tree, and the same compiled model
(masses, inertias, gears, ranges, timestep). What cannot be said in a file is refused in one line:
a task that is a program (``gantry-pick``), a model built in code, a parameter the file's tree has
no place for. Values are SI numbers (``repr``: exact), or the engineering text that reads back to
the same float (``"25mm"``, ``"6bar"``).
"""

import json
import math
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from pneumanip.errors import ConfigError
from pneumanip.params.config import get_path, leaf_items, leaf_paths
from pneumanip.params.units import BARE, axis_dimension, field_dimension, format_value, parse_value
from pneumanip.scenes.base import Scene
from pneumanip.scenes.describe import valve_kind

MODEL_FIELDS = ("body_mass", "body_inertia", "body_pos", "geom_size", "geom_friction", "jnt_range", "dof_armature",
                "dof_damping", "actuator_gear", "actuator_gainprm", "actuator_biasprm", "actuator_ctrllimited",
                "actuator_trntype", "actuator_trnid")
"""The compiled model's arrays an exported file must reproduce."""
OWN_KEYS = ("drives", "encoder", "pressure_sensor", "timestep_s")
"""Top-level keys of the tree the file states in its own tables (the rest go under ``[set]``)."""


def _value(value, dimension: str) -> str:
    """``value`` as TOML: the engineering text when it reads back to the same float, else exact SI."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return {math.inf: "inf", -math.inf: "-inf"}.get(value, "nan")
        if dimension != BARE:
            text = format_value(value, dimension)
            try:
                if parse_value(text, dimension=dimension) == value:
                    return json.dumps(text)
            except ConfigError:
                pass
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_value(v, dimension) for v in value) + "]"
    raise ConfigError(f"cannot write a {type(value).__name__} in a scene file: {value!r}")


def _key(path: str) -> str:
    return ".".join(p if p.replace("_", "").isalnum() else json.dumps(p) for p in path.split("."))


def _drive_lines(drive) -> list[str]:
    lines = [f"[drives.{_key(drive.name)}]", f"actuator = {json.dumps(drive.actuator)}",
             f"valve.kind = {json.dumps(valve_kind(drive.valve))}"]
    for path, value, _ in leaf_items(drive):
        if path in ("name", "actuator", "valve.positions") or value is None:
            continue
        lines.append(f"{_key(path)} = {_value(value, field_dimension(path))}")
    return lines


def _sensor_lines(prefix: str, sensor, unit: str) -> list[str]:
    out = []
    for path, value, _ in leaf_items(sensor):
        dim = field_dimension(path)
        if prefix == "encoder" and dim == "length":
            dim = axis_dimension(unit)  # an encoder's counts are in its joint's unit
            dim = dim if dim == "length" else BARE  # a hinge's in rad, bare (--set reads _m as a length)
        out.append(f"{prefix}.{_key(path)} = {_value(value, dim)}")
    return out


def _text(scene: Scene, config: dict, model: Path, extra: dict) -> str:
    starts, targets = scene.default_task()
    lines = [f"# {scene.name} written as a scene file by `pneumanip scenes --export {scene.name}`: it runs as the",
             "# built-in scene does (same drives, sensors, parameters and compiled model; checked when written).",
             "# Values are SI unless they carry a unit."]
    lines += [f"# {p} ({_value(get_path(config, p), field_dimension(p)).strip(chr(34))}) is the MJCF's own here: "
              "a scene file has no such parameter; edit the MJCF to change it" for p in scene.model_parameters]
    lines += [f"name = {json.dumps(scene.name)}", f"description = {json.dumps(scene.description)}",
              f"model = {json.dumps(str(model))}"]
    if scene.unused:
        lines.append(f"without = {json.dumps(list(scene.unused))}  # what the task does not use")
    if "timestep_s" in config:
        lines.append(f"timestep_s = {_value(float(config['timestep_s']), 'time')}")
    sleeps = bool(scene.model(config).opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP)
    if sleeps != bool(mujoco.MjModel.from_xml_path(str(model)).opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP):
        lines.append(f"sleep = {'true' if sleeps else 'false'}  # MuJoCo's island sleeping, as the scene has it")
    for d in config["drives"].values():
        lines += ["", *_drive_lines(d)]
    for a in scene.axes:
        dim = axis_dimension(a.unit)
        enc, ps = scene.sensors(config, a.name)
        lines += ["", f"[axes.{_key(a.name)}]", f"joint = {json.dumps(a.joint)}", f"drive = {json.dumps(a.drive)}",
                  f"range = [{_value(a.lo, dim)}, {_value(a.hi, dim)}]", f"band = {_value(a.band, dim)}",
                  *_sensor_lines("encoder", enc, a.unit), *_sensor_lines("pressure_sensor", ps, a.unit)]
    lines += ["", "[task]"]
    for what, pos in (("start", starts), ("target", targets)):
        items = ", ".join(f"{_key(a.name)} = {_value(float(pos[a.name]), axis_dimension(a.unit))}"
                          for a in scene.axes if a.name in pos)
        lines.append(f"{what} = {{ {items} }}")
    lines += [f"controller = {json.dumps(scene.default_controller)}",
              f"duration_s = {_value(float(scene.duration_s), 'time')}"]
    if extra:
        lines += ["", "[set]"] + [f"{json.dumps(p)} = {_value(v, field_dimension(p))}" for p, v in extra.items()]
    return "\n".join(lines) + "\n"


def _same_model(scene: Scene, config: dict, file_scene, file_config: dict) -> None:
    seeds = np.zeros(1, dtype=np.uint64)
    a, b = scene.build([config], seeds=seeds), file_scene.build([file_config], seeds=seeds)
    if a.model.opt.timestep != b.model.opt.timestep:
        raise ConfigError(f"scene {scene.name!r} cannot be exported: its timestep {a.model.opt.timestep:g} s would "
                          f"be {b.model.opt.timestep:g} s in a file")
    if a.model.opt.enableflags != b.model.opt.enableflags:
        raise ConfigError(f"scene {scene.name!r} cannot be exported: its MuJoCo enable flags {a.model.opt.enableflags} "
                          f"would be {b.model.opt.enableflags} in a file")
    for f in MODEL_FIELDS:
        x, y = getattr(a.model, f), getattr(b.model, f)
        if x.shape != y.shape or not np.array_equal(x, y):
            where = ""
            if x.shape == y.shape:
                i = np.argwhere(x != y)[0]
                where = f" at {tuple(int(k) for k in i)} ({x[tuple(i)]!r} in the scene, {y[tuple(i)]!r} in the file)"
            raise ConfigError(f"scene {scene.name!r} cannot be exported: its compiled model's {f} differs from the "
                              f"MJCF's{where}; the scene writes it in code ({', '.join(scene.model_parameters)})")
    for i, d in enumerate(a.layer.drives if hasattr(a.layer, "drives") else []):
        if d != b.layer.drives[i]:
            raise ConfigError(f"scene {scene.name!r} cannot be exported: drive {d.name!r} differs in the layer")


def export_toml(scene: Scene) -> str:
    """The scene file of ``scene`` (module docstring); ConfigError, one line, saying why where it cannot be."""
    from pneumanip.scenes.file import FileScene

    if isinstance(scene, FileScene):
        raise ConfigError(f"scene {scene.name!r} is a scene file already: {scene.path}")
    if scene.export_refusal:
        raise ConfigError(f"scene {scene.name!r} cannot be written as a scene file: {scene.export_refusal}")
    model = scene.model_path()
    if model is None:
        raise ConfigError(f"scene {scene.name!r} cannot be written as a scene file: its model is built in code, "
                          "not read from an MJCF file")
    config = scene.tree()
    first = _text(scene, config, model, {})
    with tempfile.TemporaryDirectory() as tmp:  # read it back: which parameters the file's tree lacks or differs in
        path = Path(tmp) / f"{scene.name}.toml"
        path.write_text(first)
        file_tree = FileScene(str(path)).tree()
        extra, lost = {}, []
        file_paths = set(leaf_paths(file_tree))
        for p, value, _ in leaf_items(config):
            if p.split(".")[0] in OWN_KEYS:
                continue
            if p not in file_paths:
                if p not in scene.model_parameters:
                    lost.append(p)
            elif get_path(file_tree, p) != value and value is not None:
                extra[p] = value
        if lost:
            head = lost[0].split(".")[0]
            what = scene.parameter_docs.get(head, "")
            raise ConfigError(f"scene {scene.name!r} cannot be written as a scene file: its parameters {head}.* "
                              f"{f'({what}) ' if what else ''}have no place in one; the scene's Python reads them "
                              f"(lost: {', '.join(lost[:3])}{', ...' if len(lost) > 3 else ''})")
        text = _text(scene, config, model, extra)
        path.write_text(text)
        file_scene = FileScene(str(path))
        file_config = file_scene.tree()
        for p, value, _ in leaf_items(file_config):
            if p in leaf_paths(config) and get_path(config, p) != value:
                raise ConfigError(f"scene {scene.name!r} cannot be exported: {p} would be {value!r} in the file, "
                                  f"{get_path(config, p)!r} in the scene")
        for a in scene.axes:
            if file_scene.sensors(file_config, a.name) != scene.sensors(config, a.name) \
                    or file_scene.axis(a.name) != a:
                raise ConfigError(f"scene {scene.name!r} cannot be exported: axis {a.name!r} differs in the file")
        if file_scene.default_task() != scene.default_task():
            raise ConfigError(f"scene {scene.name!r} cannot be exported: its task differs in the file")
        if file_scene.controllers != scene.controllers:
            raise ConfigError(f"scene {scene.name!r} cannot be exported: a file's controllers would be "
                              f"{', '.join(file_scene.controllers)}, the scene's {', '.join(scene.controllers)}")
        _same_model(scene, config, file_scene, file_config)
    return text


__all__ = ["export_toml"]
