"""A run watched live in MuJoCo's own viewer (``pneumanip run ... --viewer``), at real time or ``--speed X``.

:class:`LiveViewer` is the ``watch`` hook of :func:`pneumanip.episode.loop.run`: called with the simulation at its
initial state and after every control period, it shows a frame every ``1 / frame_hz`` of wall time, waiting so
that simulated time runs at ``speed`` times real time. The viewer watches and nothing else: it draws a copy of
the model and of the simulation's ``MjData`` (``mj_copyData`` each frame), so what the window's panels or a
mouse perturbation change never reaches the run, and a run gives bit-identical results with and without it.

The passive viewer's own Run/Pause control is disabled (the caller steps the physics); its pause is the
space bar, through ``key_callback``, as MuJoCo's Python documentation gives it. While paused the run's
simulated time stands still and the window stays live; closing the window stops the run where it is
(``RunResult.stopped_early``).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Callable

import mujoco

from pneumanip.errors import ConfigError

FRAME_HZ = 60.0
"""Frames shown per second of wall time (assumed: a common display's refresh rate, MuJoCo's viewer's own)."""
MAX_LAG_S = 0.1
"""A run further behind its wall-clock schedule than this (a slow model, a paused process) is re-anchored rather
than raced to catch up, s (MuJoCo's ``simulate`` does the same, its ``MAX_SYNC_MISALIGN`` is 0.1 s)."""
LAUNCH_TIMEOUT_S = 120.0
"""How long to wait for the viewer's window, s (assumed: software OpenGL under Xvfb on a busy 2-core machine
took 4-9 s here)."""
INSTALL_HINT = "apt-get install xvfb libgl1-mesa-dri libglx-mesa0, then run under xvfb-run -a"
"""What a machine without a display or OpenGL needs (Debian and Ubuntu package names; GLFW itself comes with
the ``glfw`` Python package, a dependency of ``mujoco``)."""
_SPACE = 32  # GLFW's key code of the space bar


def check_speed(speed) -> float:
    """``speed`` (times real time) if it is a positive finite number, else ConfigError naming ``--speed``."""
    try:
        value = float(speed)
    except (TypeError, ValueError):
        value = math.nan
    if isinstance(speed, bool) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"--speed must be a positive number (times real time, e.g. 0.25 or 4), got {speed!r}")
    return value


def check_display() -> None:
    """Raise ConfigError, before a run starts, where no viewer window can open (no display, no GLFW)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError(f"--viewer needs a display, and DISPLAY and WAYLAND_DISPLAY are unset; {INSTALL_HINT}")
    try:
        import glfw
        import mujoco.viewer  # noqa: F401
    except Exception as exc:  # an ImportError, or glfw's own when its library is missing
        raise ConfigError(f"--viewer needs GLFW ({str(exc).strip().splitlines()[0]}); {INSTALL_HINT}") from None
    if not glfw.init():  # the viewer's thread calls it again; a second call returns at once
        raise ConfigError(f"--viewer: GLFW cannot open the display {os.environ.get('DISPLAY', '')!r}; {INSTALL_HINT}")
    # an OpenGL window, hidden: without one the viewer's thread would fail where nobody waits for it
    glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
    window = glfw.create_window(64, 64, "pneumanip", None, None)
    glfw.default_window_hints()
    if not window:
        raise ConfigError(f"--viewer: no OpenGL window opens on the display {os.environ.get('DISPLAY', '')!r}; "
                          f"{INSTALL_HINT}")
    glfw.destroy_window(window)


class LiveViewer:
    """MuJoCo's passive viewer, paced so that simulated time runs at ``speed`` times real time.

    A frame is due every ``speed / frame_hz`` of simulated time; at a frame the viewer waits until the
    wall clock reaches ``wall_0 + (t - t_0) / speed``, copies the simulation's state into its own
    ``MjData`` and syncs. Between frames a call costs a comparison. Pausing (the space bar) and a run
    that falls more than :data:`MAX_LAG_S` behind re-anchor ``(t_0, wall_0)``, so the run never races
    to catch up.

    Args:
      speed: simulated seconds per wall-clock second (1: real time).
      frame_hz: frames per wall-clock second.
      show_ui: show the viewer's side panels (Tab and Shift+Tab toggle them either way).
      launch: ``mujoco.viewer.launch_passive`` or a stand-in with its signature (tests).
      clock, sleep: the wall clock, s, and how to wait (tests pass a simulated clock).

    Attributes:
      paused: whether the space bar has paused the run.
      frames: frames shown so far.
    """

    def __init__(self, speed: float = 1.0, *, frame_hz: float = FRAME_HZ, show_ui: bool = False,
                 launch: Callable | None = None, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep):
        self.speed = check_speed(speed)
        if not (math.isfinite(frame_hz) and frame_hz > 0):
            raise ConfigError(f"frame_hz must be a positive number of Hz, got {frame_hz!r}")
        self.frame_hz = float(frame_hz)
        self.show_ui = bool(show_ui)
        self._launch, self._clock, self._sleep = launch, clock, sleep
        self.handle = None
        self.paused = self._shown_paused = False
        self.frames = 0
        self._thread = None

    def _on_key(self, key: int) -> None:  # called on the viewer's thread
        if key == _SPACE:
            self.paused = not self.paused

    def _open(self, sim) -> None:
        if sim.data is None:
            raise ConfigError(f"the live viewer shows one simulation, got a batch of {sim.nsim}")
        self._model = _copy_model(sim.model)
        self._data = mujoco.MjData(self._model)
        mujoco.mj_copyData(self._data, self._model, sim.data)
        launch = self._launch
        if launch is None:
            from mujoco import viewer

            launch = viewer.launch_passive
        before = set(threading.enumerate())
        got: list = []

        def open_window():  # launch_passive waits, without a timeout, for a window its own thread may not open
            try:
                got.append(launch(self._model, self._data, key_callback=self._on_key, show_left_ui=self.show_ui,
                                  show_right_ui=self.show_ui))
            except Exception as exc:
                got.append(exc)

        opener = threading.Thread(target=open_window, daemon=True)
        opener.start()
        opener.join(LAUNCH_TIMEOUT_S)
        if not got or isinstance(got[0], Exception):
            why = f"failed ({str(got[0]).strip()[:200]})" if got else f"did not open in {LAUNCH_TIMEOUT_S:g} s"
            raise ConfigError(f"the viewer's window {why}; {INSTALL_HINT}")
        self.handle = got[0]
        # the thread that runs the window: joined on close, so the process never exits while it tears down
        self._thread = next((t for t in threading.enumerate() if t not in before and t.daemon and t is not opener),
                            None)
        with self.handle.lock():  # the model's own framing: <statistic> and <visual><global azimuth elevation>
            mujoco.mjv_defaultFreeCamera(self._model, self.handle.cam)

    def _show(self, sim, t: float) -> None:
        """Copy the simulation's state into the viewer's data and draw it."""
        h = self.handle
        with h.lock():
            mujoco.mj_copyData(self._data, self._model, sim.data)
            mujoco.mj_forward(self._model, self._data)  # the copy's kinematics at its own qpos
        if self.paused != self._shown_paused:  # set_texts waits for the window to draw it: only on a change
            self._shown_paused = self.paused
            if self.paused:
                h.set_texts((None, None, f"paused at t = {t:.3f} s", "space resumes"))
            else:
                h.clear_texts()
        h.sync()
        self.frames += 1

    def __call__(self, sim, t: float) -> bool:
        """Show the state at time ``t`` when a frame is due, keeping pace; False once the window is closed."""
        if self.handle is None:
            self._open(sim)
            self._show(sim, t)
            self._anchor(t)
            return self.handle.is_running()
        if t < self._next_t:
            return True
        if not self.handle.is_running():
            return False
        wait = self._wall0 + (t - self._t0) / self.speed - self._clock()
        if wait > 0:
            self._sleep(wait)
        elif wait < -MAX_LAG_S:  # slower than the schedule: start a new one here
            self._anchor(t)
        self._show(sim, t)
        if self.paused:
            while self.paused and self.handle.is_running():
                self._sleep(1.0 / self.frame_hz)
                self._show(sim, t)
            self._anchor(t)
        self._next_t = max(self._next_t + self.speed / self.frame_hz, t)  # on average frame_hz, whatever the period
        return self.handle.is_running()

    def _anchor(self, t: float) -> None:
        self._t0, self._wall0 = t, self._clock()
        self._next_t = t + self.speed / self.frame_hz

    def close(self) -> None:
        """Close the window and wait for its thread to finish; safe to call twice."""
        if self.handle is not None:
            self.handle.close()
            if self._thread is not None:
                self._thread.join(timeout=10.0)
            self.handle = None


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy the viewer's panels may edit (its Physics section writes ``opt``) without touching the run's."""
    import copy

    return copy.copy(model)


__all__ = ["FRAME_HZ", "INSTALL_HINT", "LiveViewer", "check_display", "check_speed"]
