"""The recorder :func:`pneumanip.episode.loop.run` calls: ``start(...)`` once, ``log(...)`` after every control period,
``close()`` in a ``finally``.

Samples are buffered for at most :data:`SEND_PERIOD_S` of simulated time or :data:`SEND_WALL_S` of wall time
(:data:`FILE_SEND_WALL_S` with no viewer), then sent and flushed, so the file grows as the run goes and the
recorder's memory stays bounded: the buffer holds at most one period, and the file's chunk index (which the
writer keeps until the footer) gains one row per entity per send. :meth:`RerunRecorder.close` sends the rest
and writes the RRD footer, so a run stopped by ``KeyboardInterrupt`` or divergence leaves a file ``rerun rrd
verify`` accepts. A killed process (SIGKILL) leaves every flushed chunk readable but no footer; ``rerun rrd
optimize killed.rrd -o fixed.rrd`` writes a complete copy.
"""

from __future__ import annotations

import math
import os
import socket
import sys
import time
import uuid
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from pneumanip.actuators.air import mass_to_normal_litres
from pneumanip.actuators.valves import PROPORTIONAL
from pneumanip.errors import ConfigError
from pneumanip.recording._flush import flush_file
from pneumanip.recording._names import APPLICATION_ID, TIMELINE, entity_path, xyzw
from pneumanip.recording.blueprint import DrivePanel, make_blueprint, pressure_top_bar
from pneumanip.recording.geometry import body_names, floor_under, framing_camera, machine_bounds, static_geoms
from pneumanip.recording.series import Samples, data_series, parameters_property, shown_series

SEND_PERIOD_S = 10.0
"""Simulated time between sending the buffered samples and flushing them to the sinks, s.

Each send adds one chunk per entity, and the writer keeps a row of the file's chunk index per chunk until
the footer: fewer, longer chunks keep a long run's memory flat."""
SEND_WALL_S = 0.5
"""Wall-clock time after which buffered samples are sent anyway when a viewer watches (it stays live), s."""
FILE_SEND_WALL_S = 5.0
"""The same for a file alone, s (what a killed process loses at most): longer, as each send adds index rows
(about 1.6 kB per entity, rerun 0.45-0.46); on a loaded machine every 0.5 s grew a 600 s run by 45 MB."""
VIEWER_PORT = 9876
"""The port a spawned viewer listens on (rerun's default)."""
CLOSE_TIMEOUT_S = 10.0  # how long close() waits for a viewer to take what is left, s (a file: _flush)
_ABANDONED: list = []


def abandoned_streams() -> int:
    """Recordings whose file failed (disk full): rerun blocks forever dropping one, even at exit; end with os._exit."""
    return len(_ABANDONED)

_BIN_TOL = 1e-6  # fraction of a sample interval: sim.time is a sum of steps, 0.004 may be 0.0039999...
def _nanoseconds(t_s) -> np.ndarray:
    """Times in s as rerun durations, rounded to the ns (rerun's own conversion truncates: 0.003 s -> 2999999 ns)."""
    return np.round(np.asarray(t_s, float) * 1e9).astype("timedelta64[ns]")


def _port_open(port: int, timeout_s: float = 0.5) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=timeout_s):
            return True
    except OSError:
        return False


def _warn(message: str) -> None:
    print(f"pneumanip.recording: {message}", file=sys.stderr, flush=True)


class RerunRecorder:
    """Records a run of :func:`pneumanip.episode.loop.run` to rerun.

    One simulation of a batch is recorded (``sim_index``). Geometry, poses, axis, drive, controller and air
    signals go to the entities listed in the package docstring (:mod:`pneumanip.recording`), on ``sim_time``.

    Args:
      path: the ``.rrd`` file to write as the run goes (None: no file).
      spawn: also start a rerun viewer and stream to it live. If none can be started (no display, no
        ``rerun`` executable), says so on stderr and records to ``path`` only.
      display_hz: rate of the body poses (3D view), Hz.
      scalar_hz: rate of the time series, Hz.
      sim_index: which simulation of a batch to record.

    Attributes:
      recording_id: the rerun recording id of the current (last) run, or None before ``start``.
      blueprint: the layout sent with it (:func:`~pneumanip.recording.blueprint.make_blueprint`), or None.

    Raises:
      ConfigError: (a ``ValueError``) when nothing would be recorded, a rate is
        not a positive finite number, or ``sim_index`` is not an integer >= 0.
    """

    def __init__(
        self,
        path: str | os.PathLike | None = None,
        *,
        spawn: bool = False,
        display_hz: float = 60.0,
        scalar_hz: float = 250.0,
        sim_index: int = 0,
    ):
        if path is None and not spawn:
            raise ConfigError("RerunRecorder needs a path, spawn=True or both; got path=None, spawn=False")
        for name, hz in (("display_hz", display_hz), ("scalar_hz", scalar_hz)):
            if isinstance(hz, bool) or not isinstance(hz, (int, float)) or not math.isfinite(hz) or hz <= 0:
                raise ConfigError(f"{name} must be a positive number of Hz, got {hz!r}")
        if isinstance(sim_index, bool) or not isinstance(sim_index, (int, np.integer)) or sim_index < 0:
            raise ConfigError(f"sim_index must be an integer >= 0, got {sim_index!r}")
        self.path = None if path is None else Path(path)
        self.spawn = bool(spawn)
        self.display_hz = float(display_hz)
        self.scalar_hz = float(scalar_hz)
        self.sim_index = int(sim_index)
        self.recording_id: str | None = None
        self.blueprint: rrb.Blueprint | None = None
        self._file: rr.RecordingStream | None = None
        self._viewer: rr.RecordingStream | None = None
        self._scalars = self._poses = None

    # ------------------------------------------------------------------
    @property
    def _streams(self) -> list[rr.RecordingStream]:
        return [s for s in (self._file, self._viewer) if s is not None]

    def _new_stream(self) -> rr.RecordingStream:
        s = rr.RecordingStream(application_id=APPLICATION_ID, recording_id=self.recording_id)
        s.set_log_time_enabled(False)  # wall-clock time is noise here; sim_time is the timeline
        s.set_log_tick_enabled(False)
        return s

    def _start_viewer(self, blueprint: rrb.Blueprint) -> rr.RecordingStream | None:
        """A stream connected to a freshly spawned (or already running) viewer, or None if none starts."""
        fallback = f"recording to {self.path} only" if self.path is not None else "nothing is recorded"
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            _warn(f"no display (DISPLAY and WAYLAND_DISPLAY unset), not starting a rerun viewer; {fallback}")
            return None
        exe = next((p for p in (Path(sys.executable).with_name(n) for n in ("rerun", "rerun.exe")) if p.exists()), None)
        stream = self._new_stream()
        try:
            rr.spawn(port=VIEWER_PORT, connect=False, executable_path=None if exe is None else str(exe),
                     recording=stream)
            if not _port_open(VIEWER_PORT):
                raise RuntimeError(f"no viewer is listening on port {VIEWER_PORT}")
            stream.connect_grpc(f"rerun+http://127.0.0.1:{VIEWER_PORT}/proxy", default_blueprint=blueprint)
        except Exception as exc:  # any failure to show a viewer must not stop the run
            _warn(f"could not start a rerun viewer ({str(exc).strip().splitlines()[0]}); {fallback}")
            return None
        return stream

    def _each(self, method: str, *args, **kwargs) -> None:
        """Call ``method`` on every stream; a viewer that fails is dropped, the file is never."""
        for s in self._streams:
            try:
                getattr(s, method)(*args, **kwargs)
            except Exception as exc:
                if s is not self._viewer:
                    raise
                _warn(f"lost the rerun viewer ({exc}); recording continues without it")
                self._viewer = None

    # ------------------------------------------------------------------
    def start(self, *, scene, sim, config, controller: str, seed: int, axes, target, controllers) -> None:
        """Open the sinks, send properties, blueprint and static geometry, and log the initial state.

        Args:
          scene: the :class:`~pneumanip.scenes.base.Scene` (its ``name``).
          sim: the :class:`~pneumanip.sim.simulation.Simulation`, reset to the start.
          config: the run's parameter tree.
          controller: the controller's name.
          seed: the run's seed.
          axes: the scene's :class:`~pneumanip.scenes.base.Axis` tuple.
          target: ``(nsim, naxis)`` targets, in axis order.
          controllers: the scene's controllers by name (each with ``axes`` and, optionally, ``signals()``).
        """
        self.close()
        if self.sim_index >= sim.nsim:
            raise ConfigError(f"sim_index must be < nsim = {sim.nsim}, got {self.sim_index}")
        try:
            self._start(scene, sim, config, controller, seed, axes, target, controllers)
        except BaseException:
            self.close()  # run() only closes a recorder it started: leave no half-written file open
            raise

    def _start(self, scene, sim, config, controller, seed, axes, target, controllers) -> None:
        i = self.sim_index
        self._scalars = self._poses = None
        model = sim.model
        self.recording_id = uuid.uuid4().hex
        self._setup_series(sim, axes, target, controllers)
        self._kin = mujoco.MjData(model)
        self._bounds = machine_bounds(model, self._kinematics(sim))
        camera = framing_camera(*self._bounds, model.vis.global_.azimuth, model.vis.global_.elevation)
        self.blueprint = blueprint = make_blueprint(axes, self._drive_panels, self._signals, camera=camera,
                                                    active_axis=getattr(scene, "main_axis", None))
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self._new_stream()
            self._file.save(self.path, default_blueprint=blueprint)
        if self.spawn:
            self._viewer = self._start_viewer(blueprint)

        self._each("send_recording_name", f"{scene.name} / {controller} / seed {seed}")
        self._each("send_property", "run", rr.AnyValues(
            scene=scene.name, controller=controller, seed=int(seed), nsim=int(sim.nsim), sim_index=i,
            axes=[a.name for a in axes], units=[a.unit for a in axes], targets=np.asarray(target[i], float),
            bands=np.array([a.band for a in axes], float), drives=[a.drive for a in axes],
            controllers=[f"{key}: {' '.join(getattr(ctl, 'axes', (key,)))}" for key, ctl in controllers.items()],
        ))
        self._each("send_property", "parameters", parameters_property(config))

        self._each("log", "world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        names = body_names(model)
        for path, pose, prim in static_geoms(model, names, floor_under(*self._bounds)):
            self._each("log", path, pose, prim, static=True)
        # bodies welded to the world never move: one static pose; the world body is the frame itself
        d = self._kin
        welded = [b for b in range(1, model.nbody) if model.body_weldid[b] == 0 and model.body_mocapid[b] < 0]
        for b in welded:
            self._each("log", entity_path("world", names[b]), rr.Transform3D(
                translation=d.xpos[b], quaternion=xyzw(d.xquat[b])), static=True)
        self._bodies = np.array([b for b in range(1, model.nbody) if b not in welded], dtype=np.int64)
        # one period's samples, and a frame's more (the send is checked once a frame)
        self._scalars = Samples((len(self._series),), math.ceil((SEND_PERIOD_S + 2 / self.display_hz) * self.scalar_hz))
        self._poses = Samples((len(self._bodies), 7), math.ceil(SEND_PERIOD_S * self.display_hz) + 2)
        self._body_paths = [entity_path("world", names[b]) for b in self._bodies]

        for path, name, colour in self._series:
            self._each("log", path, rr.SeriesLines(names=name, colors=colour), static=True)
        for path, names, colours, widths, _, _, _ in self._shown:
            self._each("log", path, rr.SeriesLines(names=names, colors=colours, widths=widths), static=True)

        t = sim.time
        self._scalar_bin = math.floor(t * self.scalar_hz + _BIN_TOL)
        self._display_bin = math.floor(t * self.display_hz + _BIN_TOL)
        self._sample_scalars(sim, t, sim.qpos[:, self._qadr], controllers)
        self._sample_poses(sim, t)
        self._send()

    def _setup_series(self, sim, axes, target, controllers) -> None:
        """Resolve every series' source once (ids, indices) and its path, label and colour."""
        model, layer, i = sim.model, sim.layer, self.sim_index
        jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, a.joint) for a in axes]
        self._qadr = np.array([sim.qpos_index(a.joint) for a in axes], dtype=np.int64)  # raises on unknown joints
        self._dof = np.array([model.jnt_dofadr[j] for j in jids], dtype=np.int64)
        self._target = np.asarray(target[i], float).copy()
        self._prop = np.array([j for j, d in enumerate(layer.drives) if d.valve.kind == PROPORTIONAL], dtype=np.int64)
        self._onoff = np.array([j for j, d in enumerate(layer.drives) if d.valve.kind != PROPORTIONAL], dtype=np.int64)
        # controller signals: (key in ``controllers``, entity name, [(signal, series names)]); a
        # controller of one axis files its signals under the axis, a group under its own key
        self._signals = []
        for key, ctl in controllers.items():
            if not hasattr(ctl, "signals"):
                continue
            owned = tuple(getattr(ctl, "axes", (key,)))
            where = owned[0] if len(owned) == 1 else key
            sigs = []
            for sig, value in ctl.signals().items():
                n = np.ravel(np.asarray(value)[i]).size
                sigs.append((sig, [sig] if n == 1 else [f"{sig}_{k}" for k in range(n)]))
            self._signals.append((key, where, sigs))
        self._series = data_series(axes, layer.names, [layer.names[j] for j in self._prop],
                                   [layer.names[j] for j in self._onoff], self._signals)
        self._air_col = len(self._series) - 1
        self._shown = shown_series(axes, layer.names)
        supply = layer.param("supply_pa")[i]
        full_scale = layer.param("full_scale_ma")[i]
        self._drive_panels = [DrivePanel(d, j in set(self._prop.tolist()), pressure_top_bar(supply[j]),
                                         float(full_scale[j])) for j, d in enumerate(layer.names)]

    # ------------------------------------------------------------------
    def log(self, *, sim, t: float, position, controllers) -> None:
        """Sample the state after a control period; send and flush every :data:`SEND_PERIOD_S`.

        Args:
          sim: the simulation, just stepped.
          t: the simulation time, s.
          position: ``(nsim, naxis)`` axis positions, in axis order.
          controllers: the scene's controllers by name (each with ``axes`` and, optionally, ``signals()``).
        """
        if self._file is None and self._viewer is None:
            return
        b = math.floor(t * self.scalar_hz + _BIN_TOL)
        if b > self._scalar_bin:
            self._scalar_bin = b
            self._sample_scalars(sim, t, position, controllers)
        b = math.floor(t * self.display_hz + _BIN_TOL)
        if b > self._display_bin:
            self._display_bin = b
            self._sample_poses(sim, t)
            # checked once a frame: every SEND_PERIOD_S of sim time, or SEND_WALL_S of wall time
            if t >= self._next_send or time.perf_counter() >= self._next_send_wall:
                self._send()

    def _sample_scalars(self, sim, t, position, controllers) -> None:
        layer = sim.layer
        i, na, nd, npr = self.sim_index, len(self._dof), len(layer.names), len(self._prop)
        if self._scalars.full:
            self._send()
        row = self._scalars.next(t)
        pos = row[:na]
        pos[:] = position[i]
        row[na : 2 * na] = self._target
        np.subtract(self._target, pos, out=row[2 * na : 3 * na])
        row[3 * na : 4 * na] = sim.qvel[i, self._dof]
        k = 4 * na
        row[k : k + nd] = layer.state("p_a_pa")[i]
        row[k + nd : k + 2 * nd] = layer.state("p_b_pa")[i]
        k += 2 * nd
        row[k : k + npr] = layer.state("current_ma")[i, self._prop]
        row[k + npr : k + 2 * npr] = layer.cmd[i, self._prop]
        k += 2 * npr
        row[k : k + len(self._onoff)] = layer.cmd[i, self._onoff]
        k += len(self._onoff)
        for key, _, sigs in self._signals:
            values = controllers[key].signals()
            for sig, names in sigs:
                n = len(names)
                row[k : k + n] = np.ravel(values[sig][i]) if n > 1 else values[sig][i]
                k += n
        row[k] = sim.air_drawn_kg()[i]  # kg here (a sleeping drive's to the last step); normal litres when sent

    def _kinematics(self, sim) -> mujoco.MjData:
        """Body poses at the recorded simulation's current ``qpos``.

        Computed here rather than read from ``sim.xpos``: after ``mj_step2`` a
        single simulation's ``xpos`` still holds the kinematics of the step's
        start, one physics step behind ``qpos``.
        """
        d = self._kin
        d.qpos[:] = sim.qpos[self.sim_index]
        if sim.data is not None and sim.model.nmocap:
            d.mocap_pos[:], d.mocap_quat[:] = sim.data.mocap_pos, sim.data.mocap_quat
        mujoco.mj_kinematics(sim.model, d)
        return d

    def _sample_poses(self, sim, t) -> None:
        d = self._kinematics(sim)
        if self._poses.full:
            self._send()
        row = self._poses.next(t)
        row[:, :3], row[:, 3:] = d.xpos[self._bodies], d.xquat[self._bodies]

    def _send(self) -> None:
        """Send the buffered samples as columns, then flush them to the sinks."""
        # take the buffers first: an interrupt while sending loses the rest of this batch, never repeats it
        if self._scalars is None:  # start() failed before the first sample: nothing to send
            return
        ts, values = self._scalars.take()
        tp, poses = self._poses.take()  # (nframe, nbody, 7): x y z, w x y z
        if len(ts):
            values[:, self._air_col] = mass_to_normal_litres(values[:, self._air_col])
            index = [rr.TimeColumn(TIMELINE, duration=_nanoseconds(ts))]
            for j, (path, _, _) in enumerate(self._series):
                self._each("send_columns", path, indexes=index, columns=rr.Scalars.columns(scalars=values[:, j]))
            for path, _, _, _, cols, factor, consts in self._shown:
                shown = np.empty((len(ts), len(cols) + len(consts)))
                np.multiply(values[:, cols], factor, out=shown[:, : len(cols)])
                shown[:, len(cols):] = consts
                self._each("send_columns", path, indexes=index, columns=rr.Scalars.columns(scalars=shown))
        if len(tp):
            index = [rr.TimeColumn(TIMELINE, duration=_nanoseconds(tp))]
            for k, path in enumerate(self._body_paths):
                self._each("send_columns", path, indexes=index, columns=rr.Transform3D.columns(
                    translation=poses[:, k, :3], quaternion=xyzw(poses[:, k, 3:])))
        self._each("flush", timeout_sec=0.0)  # start writing now, don't wait: close() waits
        if len(ts) or len(tp):
            self._next_send = max([*ts[-1:], *tp[-1:]]) + SEND_PERIOD_S * (1 - _BIN_TOL)
        self._next_send_wall = time.perf_counter() + (SEND_WALL_S if self._viewer is not None else FILE_SEND_WALL_S)

    def close(self) -> None:
        """Send what is buffered, flush, finalise the file and disconnect; safe to call twice.

        Raises OSError if the file could not be written (disk full); its stream is kept (abandoned_streams)."""
        if not self._streams:
            return
        failed = None
        try:
            self._send()
        finally:
            for s in self._streams:
                try:
                    flush_file(s, self.path) if s is self._file else s.flush(timeout_sec=CLOSE_TIMEOUT_S)
                except Exception as exc:  # a lost viewer must not stop the file from being finalised
                    if s is self._file:
                        failed = exc
                        _ABANDONED.append(s)  # disconnecting (or dropping) a failed stream blocks forever
                        continue
                    _warn(f"lost the rerun viewer ({exc})")
                s.disconnect()
            self._file = self._viewer = None
        if failed is not None:
            raise OSError(f"rerun: {str(failed).strip().splitlines()[0]}")


__all__ = ["FILE_SEND_WALL_S", "SEND_PERIOD_S", "SEND_WALL_S", "VIEWER_PORT", "RerunRecorder"]
