"""MuJoCo's C batch (``mjbatch.h``, in the wheel's ``libmujoco``) through ctypes, with ``mjb_apply``.

``mujoco.batch.Batch`` wraps the same C batch but not ``mjb_apply``, which runs a C function on
every simulation on the batch's own threads (``mjfBatchFunc(m, d, sim, arg)``), with the
simulation's state loaded into ``d`` and saved back after. That is where the pneumatic layer
steps a batch (:meth:`pneumanip.actuators.layer.PneumaticLayer.steps_in_batch`, a numba ``cfunc``): layer and
``mj_step`` together for a whole control period, in MuJoCo's threads, not serially after them.
This module binds what :mod:`pneumanip.sim.simulation` uses: state rows, outputs, expanded model fields,
reset, forward, step, apply, warnings and errors, with the semantics of ``mujoco.batch.Batch``
(state fields are live views of the rows; outputs are copied out after every call).

:func:`field_offsets` finds where ``mjData`` and ``mjModel`` hold the fields the compiled function
reads (the pointers to ``qpos``, ``ctrl``, ``dof_frictionloss``, ...), by looking for the known
addresses of a real ``MjData``'s arrays in its struct: no struct layout is assumed.
"""

import ctypes
import functools
from pathlib import Path

import mujoco
import numpy as np

from pneumanip.errors import ConfigError, SimulationDiverged

_c_int_p = ctypes.POINTER(ctypes.c_int)


class _Config(ctypes.Structure):  # mjBatchConfig
    _fields_ = [("nthread", ctypes.c_int), ("persistent", ctypes.c_ubyte)]


@functools.cache
def _lib() -> ctypes.CDLL:
    lib = ctypes.CDLL(str(next(Path(mujoco.__file__).parent.glob("libmujoco.so*"))))
    vp, i = ctypes.c_void_p, ctypes.c_int
    for name, res, args in (
        ("mjb_makeBatch", vp, [vp, i, ctypes.POINTER(_Config), ctypes.c_char_p, i]),
        ("mjb_deleteBatch", None, [vp]),
        ("mjb_nstate", i, [vp]),
        ("mjb_state", vp, [vp]),
        ("mjb_stateComponent", vp, [vp, i, _c_int_p]),
        ("mjb_warning", vp, [vp]),
        ("mjb_status", vp, [vp]),
        ("mjb_error", ctypes.c_char_p, [vp, i]),
        ("mjb_output", vp, [vp, ctypes.c_char_p, _c_int_p, _c_int_p]),
        ("mjb_expand", vp, [vp, ctypes.c_char_p, _c_int_p, _c_int_p]),
        ("mjb_step", i, [vp, vp, i, i, i]),
        ("mjb_forward", i, [vp, vp, i, i]),
        ("mjb_reset", i, [vp, vp, i, vp, i]),
        ("mjb_apply", i, [vp, vp, i, vp, vp, i]),
    ):
        f = getattr(lib, name)
        f.restype, f.argtypes = res, args
    return lib


class _Memory:
    """Batch memory as a numpy array's base: keeps the batch alive while any view of it lives."""

    def __init__(self, owner, address: int, shape, dtype, strides=None):
        self._owner = owner
        self.__array_interface__ = {"data": (address, False), "shape": tuple(shape),
                                    "typestr": np.dtype(dtype).str, "strides": strides, "version": 3}


class _Handle:
    """The ``mjBatch*``; freed when the batch and every view of its memory are gone."""

    def __init__(self, address: int):
        self.address = address

    def __del__(self):
        if self.address:
            _lib().mjb_deleteBatch(self.address)
            self.address = 0


class CBatch:
    """``nsim`` simulations of a copy of ``model`` on ``nthread`` threads (0: one per CPU), as
    ``mujoco.batch.Batch(model, nsim, nthread, persistent)``, plus :meth:`apply`."""

    def __init__(self, model: mujoco.MjModel, nsim: int, nthread: int = 0, persistent: bool = False):
        for name in ("control", "passive", "act_dyn", "act_gain", "act_bias", "sensor", "contactfilter"):
            cb = getattr(mujoco, f"get_mjcb_{name}")()
            if cb is not None and not isinstance(cb, ctypes._CFuncPtr):
                raise ConfigError(f"mjcb_{name} is a Python function; the batch steps on its own threads, which "
                                  "only C callbacks (ctypes) may run on: unset it (mujoco.set_mjcb_"
                                  f"{name}(None))")
        lib = _lib()
        err = ctypes.create_string_buffer(1000)
        address = lib.mjb_makeBatch(model._address, nsim, ctypes.byref(_Config(nthread, persistent)), err, 1000)
        if not address:
            raise ConfigError(f"MuJoCo's batch: {err.value.decode(errors='replace')}")
        self._h = _Handle(address)
        self.model, self.nsim, self.persistent = model, nsim, persistent
        self.nstate = lib.mjb_nstate(address)
        self.state = np.asarray(_Memory(self._h, lib.mjb_state(address), (nsim, self.nstate), np.float64))
        self.warning = np.asarray(_Memory(self._h, lib.mjb_warning(address),
                                          (nsim, mujoco.mjtWarning.mjNWARNING.value, 2), np.int32))
        self.status = np.asarray(_Memory(self._h, lib.mjb_status(address), (nsim,), np.int32))
        self._template = mujoco.MjData(model)
        self._cache: dict[str, np.ndarray] = {}

    @property
    def address(self) -> int:
        """The ``mjBatch*``, for compiled code."""
        return self._h.address

    def bind(self, name: str) -> np.ndarray:
        """A live ``(nsim, ...)`` view of a state field (a row slice) or a read-only output (copied out
        after every call), as ``mujoco.batch.Batch.bind``."""
        if name in self._cache:
            return self._cache[name]
        component = getattr(mujoco.mjtState, f"mjSTATE_{name.upper()}", None)
        if name == "qacc_warmstart":
            component = mujoco.mjtState.mjSTATE_WARMSTART
        shape = np.shape(getattr(self._template, name))
        if component is not None:
            size = ctypes.c_int()
            first = _lib().mjb_stateComponent(self.address, int(component), ctypes.byref(size))
            col = (first - self.state.ctypes.data) // 8
            view = self.state[:, col:col + size.value]
            out = view[:, 0] if name == "time" else view.reshape(self.nsim, *shape)
        else:
            size, elem = ctypes.c_int(), ctypes.c_int()
            raw = _lib().mjb_output(self.address, name.encode(), ctypes.byref(size), ctypes.byref(elem))
            if not raw:
                raise ConfigError(f"mjData field {name!r} cannot be bound by MuJoCo's batch")
            dtype = getattr(self._template, name).dtype
            out = np.asarray(_Memory(self._h, raw, (self.nsim, *shape), dtype))
            out.flags.writeable = False
        self._cache[name] = out
        return out

    def expand(self, name: str) -> np.ndarray:
        """A model field's live per-simulation values, ``(nsim, ...)``, as ``mujoco.batch.Batch.expand``."""
        key = "model." + name
        if key not in self._cache:
            template = getattr(self.model, name)
            size, elem = ctypes.c_int(), ctypes.c_int()
            raw = _lib().mjb_expand(self.address, name.encode(), ctypes.byref(size), ctypes.byref(elem))
            if not raw:
                raise ConfigError(f"mjModel field {name!r} cannot be expanded by MuJoCo's batch")
            out = np.asarray(_Memory(self._h, raw, (self.nsim, *template.shape), template.dtype))
            out[:] = template  # expanding copies the model's value (checked here, not assumed)
            self._cache[key] = out
        return self._cache[key]

    def _check(self, nfailed: int, what: str) -> None:
        if nfailed:
            i = int(np.flatnonzero(self.status)[0])
            message = _lib().mjb_error(self.address, i).decode(errors="replace")
            raise SimulationDiverged(f"simulation {i}: MuJoCo raised in {what}: {message}", time=float("nan"),
                                     sim=i, what="mujoco")

    def reset(self, keyframe: int = -1, stage: int = mujoco.mjtStage.mjSTAGE_NONE) -> None:
        """Every simulation to ``keyframe`` (-1: the model's defaults), then forward to ``stage``."""
        keys = np.full(self.nsim, keyframe, np.int32)
        self._check(_lib().mjb_reset(self.address, None, 0, keys.ctypes.data, int(stage)), "reset")

    def forward(self, stage: int = mujoco.mjtStage.mjSTAGE_ACC) -> None:
        self._check(_lib().mjb_forward(self.address, None, 0, int(stage)), "forward")

    def step(self, nstep: int = 1, stage: int = mujoco.mjtStage.mjSTAGE_NONE) -> None:
        """``nstep`` times ``mj_step`` on every simulation, then forward to ``stage``."""
        self._check(_lib().mjb_step(self.address, None, 0, nstep, int(stage)), "mj_step")

    def apply(self, func: int, arg: int) -> None:
        """Run the C function at address ``func`` (``void(const mjModel*, mjData*, int sim, void* arg)``)
        on every simulation on the batch's threads, and save each one's state."""
        self._check(_lib().mjb_apply(self.address, None, 0, func, arg, 1), "the layer's step")


def _find_pair(address: int, first: int, second: int, what: str) -> int:
    """Offset of two adjacent words equal to ``first`` and ``second`` in the struct at ``address``, read
    512 bytes at a time up to them (so never past the struct, whose later fields span more than that)."""
    chunk, words = 64, np.zeros(0, np.uint64)
    while len(words) < 1 << 17:
        new = (ctypes.c_uint64 * chunk).from_address(address + 8 * len(words))
        words = np.concatenate([words, np.frombuffer(new, np.uint64)])
        hits = np.flatnonzero((words[:-1] == first) & (words[1:] == second))
        if hits.size:
            return int(hits[0]) * 8
    raise ConfigError(f"{what} not found in MuJoCo's struct: an unexpected MuJoCo build")


@functools.cache
def field_offsets() -> dict[str, int]:
    """Byte offsets in ``mjData`` (``d.*``) and ``mjModel`` (``m.*``) of the fields compiled code reads:
    ``d.time`` (a double) and the array pointers ``d.qpos`` ... ``m.tendon_frictionloss``.

    Found in a real model and data by their values: each pointer as the word holding its array's address
    followed by the word holding the next declared field's (``mujoco.introspect``'s order), a pair an empty
    array sharing an address cannot fake; the time as a word holding a value written to it. The only
    assumption is that two consecutive pointer fields are adjacent, which C's layout guarantees."""
    from mujoco.introspect import structs

    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j" type="slide"/><geom size=".1" mass="1"/></body>'
        '<site name="a"/><body pos="0 0 1"><site name="b"/></body></worldbody>'
        '<tendon><spatial name="t"><site site="a"/><site site="b"/></spatial></tendon>'
        '<actuator><motor joint="j"/></actuator><sensor><jointpos joint="j"/></sensor></mujoco>')
    data = mujoco.MjData(model)
    out = {}
    for prefix, obj, struct in (("d.", data, "mjData"), ("m.", model, "mjModel")):
        order = [f.name for f in structs.STRUCTS[struct].fields]
        want = ("qpos", "qvel", "ctrl", "actuator_length", "actuator_velocity", "qfrc_applied", "qfrc_bias",
                "qfrc_passive", "xfrc_applied", "tree_asleep") if struct == "mjData" else (
            "dof_frictionloss", "tendon_frictionloss")
        def nonempty(k, obj=obj, order=order):
            value = getattr(obj, order[k], None)
            return isinstance(value, np.ndarray) and value.size > 0

        for name in want:
            k = order.index(name)
            if nonempty(k + 1):  # the pair (name, next field)
                out[prefix + name] = _find_pair(obj._address, getattr(obj, name).ctypes.data,
                                                getattr(obj, order[k + 1]).ctypes.data, f"{struct}.{name}")
            else:  # (previous field, name): an empty array's address in Python is not MuJoCo's
                out[prefix + name] = 8 + _find_pair(obj._address, getattr(obj, order[k - 1]).ctypes.data,
                                                    getattr(obj, name).ctypes.data, f"{struct}.{name}")
    for value in (1234.5678901234567, -0.0625):  # two values no statistic holds, at one offset
        data.time = value
        words = np.frombuffer((ctypes.c_uint64 * (out["d.qpos"] // 8)).from_address(data._address), np.uint64)
        hits = set(np.flatnonzero(words == np.float64(value).view(np.uint64)).tolist())
        out.setdefault("times", []).append(hits)
    hits = out.pop("times")
    common = hits[0] & hits[1]
    if len(common) != 1:
        raise ConfigError("mjData.time not found in MuJoCo's struct: an unexpected MuJoCo build")
    out["d.time"] = 8 * common.pop()
    return out
