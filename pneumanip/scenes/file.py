"""Scenes from a TOML file beside the user's MJCF: pneumatic drives on any model, no Python.

The file's vocabulary is the parameter tree's: every key below a drive is the dotted path
``--set`` takes, and values take units (``"32mm"``, ``"6bar"``)::

    name = "lift"
    description = "a vertical lift on a 32 mm cylinder"
    model = "lift.xml"                      # MJCF, relative to this file
    without = ["crate"]                     # optional: bodies or world geoms of it the task does not use
    timestep_s = "1ms"                      # optional: MuJoCo's step for this scene
    sleep = true                            # optional: MuJoCo's island sleeping on (false: off; default: the MJCF's)

    [drives.lift]
    actuator = "lift"                       # optional: the MJCF actuator it drives (below)
    gear = 1                                # optional: replaces the actuator's gear
    cylinder = { bore_m = "32mm", stroke_m = "300mm", rod_m = "12mm" }
    valve = { kind = "proportional" }       # or "on-off" (5/3), "on-off-2" (5/2); other fields as --set
    supply_gauge_pa = "6bar"                # any other drive field by its name

    [axes.lift]
    joint = "lift"
    drive = "lift"
    range = ["0mm", "300mm"]
    band = "0.3mm"
    encoder = { resolution_m = "20um" }     # optional

    [task]
    start = { lift = "50mm" }
    target = { lift = "200mm" }
    controller = "servo"                    # any registered controller that fits the valve kind
    duration_s = "2s"

    [set]                                   # optional: any other --set path, e.g. a controller's gains
    "servo.ki_ma_per_m_s" = 30000

An MJCF actuator a drive names is turned into the force actuator the layer needs when the
model is compiled (``mujoco.MjSpec``: no dynamics, gain 1, no bias, no control limits), and
the conversion is reported once; the user's file is never changed. A drive that leaves out
``actuator`` binds to the one actuator on its axis' joint (named or not; an unnamed one takes
the joint's name in the compiled model), or, where the MJCF has none on that joint, to a motor
added on it.

The module is over 400 lines because a file's every key is checked here, with the error naming it,
before MuJoCo or the layer sees the model.
"""

import dataclasses
import math
import tomllib
from pathlib import Path

import mujoco

from pneumanip import mjcf
from pneumanip._files import warn_once
from pneumanip.actuators.cylinders import Cylinder
from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.sensors import Encoder, PressureSensor
from pneumanip.actuators.valves import OnOffValve, ProportionalValve
from pneumanip.controllers.base import AxisIO
from pneumanip.controllers.pointtopoint import PointToPoint
from pneumanip.errors import ConfigError, quote, short_repr
from pneumanip.params.checks import did_you_mean
from pneumanip.params.config import set_paths
from pneumanip.params.units import BARE, DIMENSIONS, _article, axis_dimension, field_dimension, parse_value
from pneumanip.scenes.base import Axis, Scene

VALVES = {"proportional": ProportionalValve, "on-off": OnOffValve, "on-off-2": lambda: OnOffValve(positions=2)}
TOP = ("name", "description", "model", "without", "timestep_s", "sleep", "drives", "axes", "task", "set")
AXIS_KEYS = ("joint", "drive", "range", "band", "encoder", "pressure_sensor")
TASK_KEYS = ("start", "target", "controller", "duration_s")


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _num(value, what: str, dimension: str) -> float:
    """SI float of a scene file's number ``value`` (TOML number or text with a unit), checked as ``--set`` checks
    it: finite, not a boolean, and of quantity ``dimension`` (a key of ``DIMENSIONS`` or ``BARE``)."""
    if isinstance(value, str):
        try:
            return parse_value(value, what=what, dimension=dimension)
        except ConfigError as exc:
            text = short_repr(value)
            raise ConfigError(str(exc) if text in str(exc) else f"{exc}, got {text}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        got = str(value).lower() if isinstance(value, bool) else short_repr(value)
        raise ConfigError(f"{what} must be a number{_allowed(dimension)}, got {got}")
    try:
        f = float(value)
    except OverflowError:  # an integer of hundreds of digits
        raise ConfigError(f"{what} must be finite, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(f):
        raise ConfigError(f"{what} must be a finite number{_allowed(dimension)}, got {short_repr(value)}")
    return f


def _allowed(dimension: str) -> str:
    if dimension == BARE:
        return " (a bare number)"
    return f" ({_article(dimension)}: a bare number in SI or text with a unit, {', '.join(DIMENSIONS[dimension])})"


def _check_name(name: str, kind: str, where: str) -> None:
    """Raise unless ``name`` can name an axis or drive: a parameter path segment and a trace column both."""
    bad = [c for c in name if c in ",=." or ord(c) < 32 or ord(c) == 127]
    if not name or bad:
        raise ConfigError(f"{where}: {kind} name {name!r} is not allowed (allowed: a non-empty name without ',', "
                          "'=', '.' or control characters)")


def _table(value, what: str, example: str) -> dict:
    """``value`` if it is a TOML table, else ConfigError naming ``what`` and showing ``example``."""
    if not isinstance(value, dict):
        raise ConfigError(f"{what} must be a table ({example}), got {short_repr(value)}")
    return value


def _mjcf_error(path: Path, exc: BaseException) -> ConfigError:
    """One line for a model MuJoCo cannot read or compile (a parse error, an include loop, a file outside
    the folder, nesting too deep)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, RecursionError):
        text = "bodies nested too deeply"
    return ConfigError(f"{path}: MuJoCo cannot read it as MJCF: {text[:200]}")


def _keys(d: dict, allowed, where: str) -> None:
    for k in d:
        if k not in allowed:
            raise ConfigError(f"{where}: unknown key {quote(k)} (allowed: {', '.join(allowed)})"
                              f"{did_you_mean(k, allowed)}")


class FileScene(Scene):
    """A scene read from a TOML file (module docstring)."""

    control_period_s = 1e-3

    def __init__(self, path: str):
        self.path = Path(path)
        try:
            doc = tomllib.loads(self.path.read_text(encoding="utf-8-sig"))
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read it ({exc.strerror})") from None
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start} is 0x{exc.object[exc.start]:02x}); "
                              "save it as UTF-8") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
        _keys(doc, TOP, str(path))
        for k in ("name", "model", "drives", "axes", "task"):
            if k not in doc:
                raise ConfigError(f"{path}: missing {k!r}")
        self.name = str(doc["name"])
        self.description = str(doc.get("description", f"a scene from {self.path.name}"))
        if not isinstance(doc["model"], str) or not doc["model"].strip():
            raise ConfigError(f"{path}: model must be the path of an MJCF file (model = \"robot.xml\"), "
                              f"got {short_repr(doc['model'])}")
        self.model_path = (self.path.parent / doc["model"]).resolve()
        _table(doc["drives"], f"{path}: drives", "[drives.<name>] with actuator, cylinder, valve")
        _table(doc["axes"], f"{path}: axes", "[axes.<name>] with joint, drive, range")
        _table(doc["task"], f"{path}: task", "[task] with start, target, controller, duration_s")
        _table(doc.get("set", {}), f"{path}: set", "[set] of \"path\" = value")
        for k in ("start", "target"):
            _table(doc["task"].get(k, {}), f"{path}: task.{k}", f"{k} = {{ <axis> = value }}")
        _keys(doc["task"], TASK_KEYS, f"{path} [task]")
        without = doc.get("without", [])
        if not isinstance(without, list) or not all(isinstance(n, str) for n in without):
            raise ConfigError(f"{path}: without must be a list of body or geom names, got {without!r}")
        self.unused = tuple(without)
        sleep = doc.get("sleep")
        if sleep is not None and not isinstance(sleep, bool):
            raise ConfigError(f"{path}: sleep must be true or false (MuJoCo's island sleeping), "
                              f"got {short_repr(sleep)}")
        self.sleep = sleep
        """MuJoCo's island sleeping (``mjENBL_SLEEP``) in the model: on, off, or None as the MJCF says."""
        self._spec_model = self._load_model(doc)
        self._bindings: dict[str, tuple[str, int, bool, str]] = {}
        self._drives, self._gears = self._read_drives(doc)
        self.axes = self._read_axes(doc)
        self.main_axis = self.axes[0].name
        task = doc["task"]
        _keys(task, TASK_KEYS, f"{path} [task]")
        main = self._drives[self.axes[0].drive].valve.kind == 0
        self.default_controller = str(task.get("controller", "servo" if main else "on-off-servo"))
        self.duration_s = _num(task.get("duration_s", 2.0), "task.duration_s", "time")
        for k in {**task.get("start", {}), **task.get("target", {})}:
            self.axis(k)
        self._starts = {k: _num(v, f"task.start.{k}", axis_dimension(self.axis(k).unit))
                        for k, v in task.get("start", {}).items()}
        self._targets = {k: _num(v, f"task.target.{k}", axis_dimension(self.axis(k).unit))
                         for k, v in task.get("target", {}).items()}
        self._set = _flat(doc.get("set", {}))
        self._file_timestep = _num(doc["timestep_s"], "timestep_s", "time") if "timestep_s" in doc else None
        m = self.model(self.default_config())
        self.keyframe = "home" if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0 else None
        dt, period = self._file_timestep or float(m.opt.timestep), self.control_period_s
        if self._file_timestep is None and dt > period:  # a published model's 10-20 ms: stepped at the period
            self._file_timestep = period
            warn_once((self.name, "dt"), f"pneumanip: warning: {self.model_path.name} steps MuJoCo at {dt * 1e3:g} ms, "
                      f"too coarse for chamber dynamics and the {period * 1e3:g} ms control period: stepped at "
                      f"{period * 1e3:g} ms (timestep_s in {self.path.name} sets another)")
        self.timestep(self.default_config(), f"{self.path}: ")  # the file's timestep_s, or the model's, checked now

    # ------------------------------------------------------------------
    def _load_model(self, doc) -> Path:
        if not self.model_path.is_file():
            raise ConfigError(f"{self.path}: model {doc['model']!r} not found ({self.model_path})")
        return self.model_path

    def _read_drives(self, doc):
        drives, gears, actuators, unbound = {}, {}, {}, set()
        for name, d in doc["drives"].items():
            where = f"{self.path} [drives.{name}]"
            d = dict(_table(d, where, "actuator, cylinder, valve"))
            _check_name(name, "drive", where)
            if "cylinder" not in d:
                raise ConfigError(f"{where}: needs cylinder (bore_m, stroke_m)")
            if "actuator" not in d:
                unbound.add(name)
                d["actuator"] = name  # a stand-in until its axis names the joint (_bind)
            cyl = d.pop("cylinder")
            if not isinstance(cyl, dict) or "bore_m" not in cyl or "stroke_m" not in cyl:
                raise ConfigError(f"{where}: cylinder needs bore_m and stroke_m")
            if not isinstance(d["actuator"], str):
                raise ConfigError(f"{where}: actuator must be the name of an MJCF actuator, got "
                                  f"{short_repr(d['actuator'])}")
            if name not in unbound and d["actuator"] in actuators:
                other = actuators[d["actuator"]]
                raise ConfigError(f"{where}: actuator {d['actuator']!r} is already drive {other!r}'s "
                                  "(allowed: one drive per actuator)")
            if name not in unbound:
                actuators[d["actuator"]] = name
            valve = dict(_table(d.pop("valve", {}), f"{where}: valve", 'valve = { kind = "proportional" }'))
            kind = valve.pop("kind", "proportional")
            if not isinstance(kind, str) or kind not in VALVES:
                raise ConfigError(f"{where}: valve kind {short_repr(kind)} is not one of {', '.join(VALVES)}"
                                  f"{did_you_mean(str(kind), VALVES)}")
            if "gear" in d:
                gear = _num(d.pop("gear"), f"drives.{name}.gear", BARE)
                if gear == 0:
                    raise ConfigError(f"drives.{name}.gear must be a finite non-zero number (metres of piston "
                                      "per unit of joint), got 0")
                gears[name] = gear
            actuator = str(d.pop("actuator"))
            size = {k: _num(cyl[k], f"drives.{name}.cylinder.{k}", "length") for k in ("bore_m", "stroke_m")}
            base = PneumaticDrive(name, actuator, Cylinder(**size), valve=VALVES[kind]())
            rest = {f"cylinder.{k}": v for k, v in cyl.items() if k not in ("bore_m", "stroke_m")}
            rest.update({f"valve.{k}": v for k, v in _flat(valve).items()})
            rest.update(_flat(d))
            tree = set_paths({"drives": {name: base}}, {f"drives.{name}.{k}": v for k, v in rest.items()})
            drives[name] = tree["drives"][name]
        self._unbound = unbound
        return drives, gears

    def _read_axes(self, doc) -> tuple[Axis, ...]:
        try:
            m = mujoco.MjModel.from_xml_path(str(self.model_path))  # names only
        except (ValueError, RecursionError) as exc:
            raise _mjcf_error(self.model_path, exc) from None
        joints = [m.joint(i).name for i in range(m.njnt)]
        axes, used = [], {}
        for name, a in doc["axes"].items():
            where = f"{self.path} [axes.{name}]"
            _table(a, where, "joint, drive, range, band, encoder")
            _check_name(name, "axis", where)
            _keys(a, AXIS_KEYS, where)
            for k in ("encoder", "pressure_sensor"):
                _table(a.get(k, {}), f"{where}: {k}", f"{k} = {{ resolution_m = \"20um\" }}" if k == "encoder"
                       else f"{k} = {{ <field> = value }}")
            joint = a.get("joint", name)
            if not isinstance(joint, str):
                raise ConfigError(f"{where}: joint must be the name of an MJCF joint, got {short_repr(joint)}")
            if joint in used:
                raise ConfigError(f"{where}: joint {joint!r} is already axis {used[joint]!r}'s (allowed: one axis "
                                  "per joint)")
            used[joint] = name
            if joint not in joints:
                raise ConfigError(f"{where}: joint {joint!r} not in {self.model_path.name} "
                                  f"(joints: {', '.join(joints)}){did_you_mean(joint, joints)}")
            drive = str(a.get("drive", name))
            if drive not in self._drives:
                raise ConfigError(f"{where}: drive {drive!r} is not one of the file's drives "
                                  f"({', '.join(self._drives)}){did_you_mean(drive, self._drives)}")
            jid = m.joint(joint).id
            if drive in self._unbound:
                self._bind(m, drive, joint, where)
            unit = {int(mujoco.mjtJoint.mjJNT_SLIDE): "m", int(mujoco.mjtJoint.mjJNT_HINGE): "rad"}.get(
                int(m.jnt_type[jid]))
            if unit is None:
                raise ConfigError(f"{where}: joint {joint!r} must be a slide or hinge joint")
            dim = axis_dimension(unit)
            rng = a.get("range", [float(v) for v in m.jnt_range[jid]])
            if not isinstance(rng, list) or len(rng) != 2:
                raise ConfigError(f"{where}: range must be [low, high], got {short_repr(rng)}")
            lo, hi = (_num(v, f"axes.{name}.range", dim) for v in rng)
            band = _num(a.get("band", 0.3e-3 if unit == "m" else math.radians(0.1)), f"axes.{name}.band", dim)
            if not lo < hi or band <= 0:
                raise ConfigError(f"{where}: range must be [low, high] with low < high and band > 0")
            j_lo, j_hi = (float(v) for v in m.jnt_range[jid])
            if m.jnt_limited[jid] and (lo < j_lo - 1e-12 or hi > j_hi + 1e-12):
                raise ConfigError(f"{where}: range {lo:g}..{hi:g} {unit} goes beyond joint {joint!r}'s limits in "
                                  f"{self.model_path.name} (allowed: within {j_lo:g}..{j_hi:g} {unit})")
            d = self._drives[drive]
            aid = self._bindings[drive][1] if drive in self._bindings else \
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, d.actuator)
            gear = self._gears.get(drive, float(m.actuator_gear[aid, 0]) if aid >= 0 else 1.0)
            x_lo, x_hi = sorted((gear * lo - d.length_at_zero_m, gear * hi - d.length_at_zero_m))
            if x_lo < -1e-9 or x_hi > d.cylinder.stroke_m + 1e-9:
                raise ConfigError(f"{where}: the range {lo:g}..{hi:g} {unit} puts the piston at {x_lo:g}..{x_hi:g} m, "
                                  f"outside the cylinder's stroke 0..{d.cylinder.stroke_m:g} m (set the drive's "
                                  "length_at_zero_m, its gear or the range)")
            self._sensors = getattr(self, "_sensors", {})
            self._sensors[name] = (Encoder(**{k: _num(v, f"axes.{name}.encoder.{k}", field_dimension(k))
                                              for k, v in a.get("encoder", {}).items()}),
                                   PressureSensor(**{k: _num(v, f"axes.{name}.pressure_sensor.{k}", field_dimension(k))
                                                     for k, v in a.get("pressure_sensor", {}).items()}))
            axes.append(Axis(name, joint, drive, unit, lo, hi, band))
        if not axes:
            raise ConfigError(f"{self.path}: no [axes]")
        for name in sorted(self._unbound - set(self._bindings)):
            raise ConfigError(f"{self.path} [drives.{name}]: leaves out actuator and no axis uses it (allowed: "
                              "name its MJCF actuator, or name the drive in an axis)")
        return tuple(axes)

    def _bind(self, m: mujoco.MjModel, drive: str, joint: str, where: str) -> None:
        """Bind drive ``drive``, which names no actuator, to joint ``joint`` of ``m``: to the one actuator acting
        on it, or to a motor added on it where there is none. The drive takes that actuator's name (an unnamed
        one, or the added motor, the joint's); ``self._bindings[drive]`` is (joint, the actuator's id in ``m``
        or -1 for one added, whether ``m`` names it, its name)."""
        jid = m.joint(joint).id
        on = [i for i in range(m.nu) if m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
              and m.actuator_trnid[i, 0] == jid]
        if len(on) > 1:
            names = ", ".join(m.actuator(i).name or f"an unnamed one (actuator {i})" for i in on)
            raise ConfigError(f"{where}: drive {drive!r} names no actuator and joint {joint!r} has {len(on)} "
                              f"({names}) (allowed: one; name it in [drives.{drive}] with actuator = \"...\")")
        aid = on[0] if on else -1
        named = aid >= 0 and bool(m.actuator(aid).name)
        used = {d.actuator: k for k, d in self._drives.items() if k not in self._unbound}
        used.update({b[3]: k for k, b in self._bindings.items()})
        if named:
            name = m.actuator(aid).name
            if name in used:
                raise ConfigError(f"{where}: drive {drive!r} names no actuator and the one on joint {joint!r}, "
                                  f"{name!r}, is already the actuator of drive {used[name]!r} (allowed: one drive "
                                  "per actuator)")
        else:
            taken = {m.actuator(i).name for i in range(m.nu)} | set(used)
            name = joint if joint not in taken else f"{joint}_{drive}"
        self._bindings[drive] = (joint, aid, named, name)
        self._drives[drive] = dataclasses.replace(self._drives[drive], actuator=name)

    # ------------------------------------------------------------------
    def default_config(self) -> dict:
        a0 = self.axes[0].name if hasattr(self, "axes") else None
        cfg = {"drives": dict(self._drives), "friction_scale": 1.0}
        if a0:
            cfg["encoder"], cfg["pressure_sensor"] = self._sensors[a0]
        if getattr(self, "_file_timestep", None):
            cfg["timestep_s"] = self._file_timestep
        return cfg

    def sensors(self, config, axis):
        """The first axis' sensors are the tree's ``encoder`` and ``pressure_sensor`` (``--set`` reaches them);
        every other axis' are its own, from the file."""
        a = self.axis(axis)
        if a.name == self.axes[0].name:
            return config["encoder"], config["pressure_sensor"]
        return self._sensors[a.name]

    def tree(self) -> dict:
        """The scene's tree with the file's ``[set]`` applied (validated like ``--set``)."""
        try:
            return set_paths(super().tree(), self._set)
        except ConfigError as exc:  # a path of no parameter here (a controller the valve kind does not take)
            raise ConfigError(f"{self.path} [set]: {exc}") from None

    def default_task(self):
        starts = {a.name: self._starts.get(a.name, a.lo + 0.5 * (a.hi - a.lo)) for a in self.axes}
        targets = {**starts, **self._targets}
        return starts, targets

    def model(self, config) -> mujoco.MjModel:
        try:
            spec = mujoco.MjSpec.from_file(str(self.model_path))
        except (ValueError, RecursionError) as exc:
            raise _mjcf_error(self.model_path, exc) from None
        mjcf.leave_out(spec, self.unused, str(self.path))
        self._name_bound(spec)
        names = [a.name for a in spec.actuators]
        for d in config["drives"].values():
            if d.actuator not in names:
                raise ConfigError(f"drive {d.name!r}: actuator {d.actuator!r} not in {self.model_path.name} "
                                  f"(actuators: {', '.join(names) or 'none'}){did_you_mean(d.actuator, names)}")
            act = spec.actuator(d.actuator)
            changed = []
            if act.dyntype != mujoco.mjtDyn.mjDYN_NONE or act.gaintype != mujoco.mjtGain.mjGAIN_FIXED \
                    or act.biastype != mujoco.mjtBias.mjBIAS_NONE or act.gainprm[0] != 1.0:
                changed.append("to a motor")
            if act.ctrllimited == mujoco.mjtLimited.mjLIMITED_TRUE:
                changed.append("without control limits")
            act.dyntype, act.gaintype, act.biastype = mujoco.mjtDyn.mjDYN_NONE, mujoco.mjtGain.mjGAIN_FIXED, \
                mujoco.mjtBias.mjBIAS_NONE
            act.gainprm[:] = 0.0
            act.gainprm[0] = 1.0
            act.biasprm[:] = 0.0
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            gear = self._gears.get(next((k for k, e in self._drives.items() if e.actuator == d.actuator), None))
            if gear is not None:
                act.gear[:] = 0.0
                act.gear[0] = gear
                changed.append(f"gear {gear:g}")
            if changed:
                warn_once((self.name, d.actuator), f"pneumanip: note: actuator {d.actuator!r} of "
                          f"{self.model_path.name} converted ({', '.join(changed)}) for drive {d.name!r}; the file "
                          "is unchanged")
        if self.sleep is not None:
            spec.option.enableflags = (spec.option.enableflags | int(mujoco.mjtEnableBit.mjENBL_SLEEP)) if self.sleep \
                else spec.option.enableflags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        try:
            return spec.compile()
        except (ValueError, RecursionError) as exc:
            raise ConfigError(f"{self.model_path}: MuJoCo cannot compile it: "
                              f"{(' '.join(str(exc).split()) or type(exc).__name__)[:200]}") from None

    def _name_bound(self, spec: mujoco.MjSpec) -> None:
        """Give each drive bound by its joint (:meth:`_bind`) its actuator in ``spec``: the joint's unnamed one
        takes the drive's actuator name, a joint with none gets a motor of that name."""
        for drive, (joint, aid, named, name) in self._bindings.items():
            if named:
                continue
            if aid >= 0:
                act = next(a for a in spec.actuators if not a.name and a.target == joint
                           and a.trntype == mujoco.mjtTrn.mjTRN_JOINT)
                act.name = name
            else:
                spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            what = "its unnamed actuator" if aid >= 0 else "a motor added on it"
            warn_once((self.name, name, "bound"), f"pneumanip: note: drive {drive!r} names no actuator: it drives "
                      f"joint {joint!r} through {what}, {name!r}")

    def make_controllers(self, name, config, sim, seeds):
        from pneumanip.controllers import get_controller

        spec = get_controller(name)
        period = self.control_period_s
        ctrls, p2p = {}, []
        for k, a in enumerate(self.axes):
            enc, ps = self.sensors(config, a.name)
            io = AxisIO(sim, a.drive, a.joint, enc, ps if spec.pressure else None, seeds, channel=4 * k, axis=a.name)
            if config["drives"][a.drive].valve.kind == 0 or (k == 0 and spec.valve == "on-off"):
                ctrls[a.name] = spec.make(io, config, period)
            else:
                p2p.append((io, a))
        if p2p:
            ctrls["point-to-point"] = PointToPoint([io for io, _ in p2p], [a.lo for _, a in p2p],
                                                   [a.hi for _, a in p2p], [a.band for _, a in p2p], period_s=period)
        return ctrls


def load_scene_file(path: str) -> FileScene:
    """The scene of the TOML file at ``path``."""
    return FileScene(path)


__all__ = ["FileScene", "load_scene_file"]
