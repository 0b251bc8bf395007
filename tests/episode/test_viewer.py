"""The live viewer (``pneumanip run --viewer``): its pacing against a simulated clock, a run unchanged by
being watched, bad input refused; and, under Xvfb, MuJoCo's own window: drawn, paused by the space bar,
closed in the middle of a run.

Oracles: the schedule ``wall = t / speed`` (a simulated clock, so nothing here is a timed assertion), the
same run without a viewer (bit-equal), and the window's own pixels. The Xvfb tests are skipped, saying
what to install, where Xvfb, xdotool, ImageMagick or Mesa's OpenGL is missing.
"""

import contextlib
import ctypes
import ctypes.util
import json
import os
import shutil
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import slide_model

from pneumanip.cli import main
from pneumanip.episode.live import FRAME_HZ, LiveViewer
from pneumanip.episode.loop import run
from pneumanip.scenes import get_scene

ROOT = Path(__file__).parents[2]


# ---------------------------------------------------------------------------------------------------------
# a stand-in for mujoco.viewer's Handle, and a clock that moves only when the viewer waits
class FakeHandle:
    def __init__(self, clock, on_sync=None):
        self.clock, self.on_sync, self.running = clock, on_sync, True
        self.frames = []  # (wall, the viewer's data.time) at every sync
        self.data = None

    def is_running(self):
        return self.running

    def lock(self):
        return contextlib.nullcontext()

    cam = mujoco.MjvCamera()

    def set_texts(self, texts):
        self.texts = texts

    def clear_texts(self):
        self.texts = None

    def sync(self):
        self.frames.append((self.clock.now, float(self.data.time)))
        if self.on_sync is not None:
            self.on_sync(self)

    def close(self):
        self.running = False


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        assert seconds > 0
        self.now += seconds


def fake_viewer(speed, on_sync=None):
    clock = Clock()
    handle = FakeHandle(clock, on_sync)

    def launch(model, data, *, key_callback, show_left_ui, show_right_ui):
        handle.data, handle.key = data, key_callback
        return handle

    return LiveViewer(speed, launch=launch, clock=clock, sleep=clock.sleep), handle, clock


def drive(viewer, duration_s, dt=1e-3):
    """Call the hook as run() does: the initial state, then every control period (a carriage at rest)."""
    m = slide_model()
    d = mujoco.MjData(m)
    sim = types.SimpleNamespace(model=m, data=d, nsim=1)
    n = int(round(duration_s / dt))
    for k in range(n + 1):
        d.time = k * dt
        if not viewer(sim, d.time):
            return d.time
    return d.time


@pytest.mark.parametrize("speed", [0.5, 1.0, 4.0])
def test_frames_are_shown_on_the_schedule_wall_equals_sim_time_over_speed(speed):
    viewer, handle, clock = fake_viewer(speed)
    drive(viewer, 2.0)
    wall, t = np.array(handle.frames).T
    np.testing.assert_allclose(wall, (t - t[0]) / speed, rtol=0, atol=1e-12)
    # a frame every speed / 60 of simulated time (to the control period)
    assert abs(len(wall) - 1 - 2.0 * FRAME_HZ / speed) <= 1
    assert np.all(np.diff(t) <= speed / FRAME_HZ + 1e-3 + 1e-9)


def test_space_pauses_simulated_time_and_the_run_resumes_on_schedule_without_racing():
    speed, npause = 2.0, 30
    state = {"paused_frames": 0}

    def on_sync(h):
        if h.data.time >= 0.5 and not state.get("pressed"):
            state["pressed"] = True
            h.key(32)  # the space bar
        elif viewer.paused:
            state["paused_frames"] += 1
            if state["paused_frames"] == npause:
                h.key(32)

    viewer, handle, clock = fake_viewer(speed, on_sync)
    drive(viewer, 1.0)
    wall, t = np.array(handle.frames).T
    k = int(np.argmax(t >= 0.5))  # the frame the space bar was pressed at
    held = t[k : k + npause + 1]
    assert np.all(held == t[k]), "simulated time moved while paused"
    np.testing.assert_allclose(np.diff(wall[k : k + npause + 1]), 1 / FRAME_HZ, atol=1e-12)  # the window stays live
    # after the pause: a new schedule from where it stopped, no catching up
    after = slice(k + npause + 1, None)
    np.testing.assert_allclose(wall[after] - wall[k + npause], (t[after] - t[k]) / speed, atol=1e-12)
    np.testing.assert_allclose(clock.now, t[-1] / speed + npause / FRAME_HZ, atol=1e-12)
    assert handle.texts is None  # the "paused" overlay is gone


def test_a_closed_window_stops_the_hook_at_the_next_frame():
    def on_sync(h):
        if h.data.time >= 0.3:
            h.running = False

    viewer, handle, _ = fake_viewer(1.0, on_sync)
    stopped_at = drive(viewer, 1.0)
    assert 0.3 <= stopped_at <= 0.3 + 1 / FRAME_HZ + 1e-3  # the frame it was closed at, or the next


def test_a_run_stopped_by_its_watch_equals_a_run_of_that_duration():
    scene = get_scene("gantry")
    stopped = run(scene, duration_s=0.4, watch=lambda sim, t: t < 0.2 - 1e-9, trajectory=True)
    short = run(scene, duration_s=0.2, trajectory=True)
    assert stopped.stopped_early and not short.stopped_early
    assert stopped.summary()["stopped_early"] is True and "stopped_early" not in short.summary()
    assert stopped.duration_s == short.duration_s and stopped.steps == short.steps
    assert np.array_equal(stopped.position, short.position)
    assert stopped.summary()["axes"] == short.summary()["axes"]


def _final_state(result_box):
    """A watch that keeps nothing but a copy of the state it saw last (what the run ended in)."""
    def watch(sim, t):
        result_box["state"] = (sim.qpos.copy(), sim.qvel.copy(), sim.layer.state("p_a_pa").copy(),
                               sim.layer.state("p_b_pa").copy(), t)
        return True
    return watch


def test_the_viewer_only_watches_the_run_is_bit_equal_without_it():
    scene = get_scene("gantry")
    plain_box, seen_box = {}, {}
    plain = run(scene, duration_s=0.3, controller="servo", trajectory=True, watch=_final_state(plain_box))
    viewer, handle, _ = fake_viewer(4.0)
    keep = _final_state(seen_box)
    seen = run(scene, duration_s=0.3, controller="servo", trajectory=True,
               watch=lambda sim, t: keep(sim, t) and viewer(sim, t))
    assert len(handle.frames) >= 4  # it drew (0.3 s at x4 and 60 frames/s)
    assert np.array_equal(plain.position, seen.position)
    for a, b in zip(plain_box["state"], seen_box["state"], strict=True):
        assert np.array_equal(a, b)
    assert plain.summary()["axes"] == seen.summary()["axes"]


def test_the_viewer_refuses_a_batch():
    viewer, _, _ = fake_viewer(1.0)
    with pytest.raises(ValueError, match="the live viewer shows one simulation, got a batch of 3"):
        run(get_scene("gantry"), duration_s=0.1, nsim=3, watch=viewer)


def test_watch_must_be_callable():
    with pytest.raises(TypeError, match=r"run\(\): watch must be callable or None, got int 5"):
        run(get_scene("gantry"), watch=5)


BAD = [
    (["run", "gantry", "--speed", "4"], r"--speed 4 paces the live viewer: it takes --viewer"),
    (["run", "gantry", "--viewer", "--speed", "0"], r"--speed must be a positive number .*got '0'"),
    (["run", "gantry", "--viewer", "--speed", "-1"], r"--speed must be a positive number .*got '-1'"),
    (["run", "gantry", "--viewer", "--speed", "nan"], r"--speed must be a positive number .*got 'nan'"),
    (["run", "gantry", "--viewer", "--speed", "inf"], r"--speed must be a positive number .*got 'inf'"),
    (["run", "gantry", "--viewer", "--speed", "fast"], r"--speed must be a positive number .*got 'fast'"),
    (["sweep", "gantry", "--n", "4", "--viewer"], r"unrecognized arguments: --viewer"),
    (["tune", "gantry", "--controller", "servo", "--viewer"], r"unrecognized arguments: --viewer"),
]


@pytest.mark.parametrize("argv,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_viewer_input_gives_one_line_and_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    import re

    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--rrd", "r.rrd"] if argv[0] == "run" else argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and re.search(message, lines[0]), captured.err
    assert "Traceback" not in captured.err and captured.out == ""
    assert os.listdir(tmp_path) == []  # nothing written


def test_no_display_is_refused_before_the_run_naming_what_to_install(capsys, monkeypatch, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "gantry", "--viewer", "--rrd", "r.rrd"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--viewer needs a display" in err[0] and "apt-get install xvfb" in err[0], err
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------------------------------------------
# MuJoCo's own window, under Xvfb
NEEDS = {"Xvfb": "xvfb", "xdotool": "xdotool", "import": "imagemagick"}
_missing = [pkg for exe, pkg in NEEDS.items() if shutil.which(exe) is None]
if ctypes.util.find_library("GLX_mesa") is None or not any(
        Path(f"/usr/lib/{arch}-linux-gnu/dri/swrast_dri.so").exists() for arch in ("x86_64", "aarch64")):
    _missing.append("libgl1-mesa-dri libglx-mesa0")  # Mesa's software OpenGL
INSTALL = f"apt-get install {' '.join(_missing)}" if _missing else ""
xvfb = pytest.mark.skipif(bool(_missing), reason=f"the live viewer's window needs Xvfb and OpenGL: {INSTALL}")


@pytest.fixture(scope="module")
def display():
    """A virtual X display (Xvfb) for the module's tests; its name, e.g. ``:57``."""
    for n in range(57, 90):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            break
    proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{n}").exists():
            break
        time.sleep(0.05)
    try:
        yield f":{n}"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def _x(display, *args, timeout=30) -> str:
    return subprocess.run(["xdotool", *args], env={**os.environ, "DISPLAY": display}, capture_output=True,
                          text=True, timeout=timeout, check=True).stdout


def find_window(display, timeout_s=120.0) -> str:
    """The id of MuJoCo's viewer window once it is shown (software OpenGL takes seconds to open it)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        out = subprocess.run(["xdotool", "search", "--onlyvisible", "--name", "^MuJoCo"],
                             env={**os.environ, "DISPLAY": display}, capture_output=True, text=True).stdout.split()
        if out:
            return out[0]
        time.sleep(0.05)
    raise AssertionError("MuJoCo's viewer window never appeared")


def screenshot(display, window) -> np.ndarray:
    """The window's pixels, ``(height, width, 3)`` uint8, as the X server holds them."""
    geometry = _x(display, "getwindowgeometry", window)
    w, h = (int(v) for v in geometry.split("Geometry:")[1].split()[0].split("x"))
    raw = subprocess.run(["import", "-window", window, "-depth", "8", "rgb:-"], env={**os.environ, "DISPLAY": display},
                         capture_output=True, timeout=60, check=True).stdout
    return np.frombuffer(raw, np.uint8)[: w * h * 3].reshape(h, w, 3)


def drawn_stats(image) -> tuple[float, float, int]:
    """``(spread, largest share, colours)``: the pixels' standard deviation (mean over R, G, B), the share of
    the window its most common colour fills, and how many colours it has."""
    flat = image.reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    return float(flat.std(axis=0).mean()), float(counts.max() / len(flat)), len(colours)


def assert_scene_drawn(image):
    """A lit, textured 3D scene, not a blank, black or loading window (one of those has a spread under 10, one
    colour over 90 % of it and a few dozen colours; the gantry's scene measured 44, 2 % and tens of thousands)."""
    spread, share, ncolour = drawn_stats(image)
    assert spread > 15 and share < 0.5 and ncolour > 1000, (spread, share, ncolour)


def screenshot_when_drawn(display, window, timeout_s=120.0) -> np.ndarray:
    """The window's pixels once its first frame is drawn (software OpenGL: seconds after it appears), or
    the last ones after ``timeout_s``, for the assertion to report."""
    end = time.monotonic() + timeout_s
    while True:
        image = screenshot(display, window)
        spread, share, ncolour = drawn_stats(image)
        if (spread > 15 and share < 0.5 and ncolour > 1000) or time.monotonic() > end:
            return image
        time.sleep(0.5)


def close_window(display, window) -> None:
    """Close the window as a window manager does when its close button is clicked (WM_DELETE_WINDOW)."""
    x11 = ctypes.CDLL("libX11.so.6")
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XInternAtom.restype = ctypes.c_ulong
    x11.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    x11.XSendEvent.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_long, ctypes.c_void_p]
    x11.XFlush.argtypes = x11.XCloseDisplay.argtypes = [ctypes.c_void_p]

    class ClientMessage(ctypes.Structure):
        _fields_ = [("type", ctypes.c_int), ("serial", ctypes.c_ulong), ("send_event", ctypes.c_int),
                    ("display", ctypes.c_void_p), ("window", ctypes.c_ulong), ("message_type", ctypes.c_ulong),
                    ("format", ctypes.c_int), ("data", ctypes.c_long * 5)]

    class Event(ctypes.Union):
        _fields_ = [("message", ClientMessage), ("pad", ctypes.c_long * 24)]

    dpy = x11.XOpenDisplay(display.encode())
    assert dpy, display
    ev = Event()
    ev.message.type, ev.message.window, ev.message.format = 33, int(window), 32  # ClientMessage
    ev.message.message_type = x11.XInternAtom(dpy, b"WM_PROTOCOLS", 0)
    ev.message.data[0] = x11.XInternAtom(dpy, b"WM_DELETE_WINDOW", 0)
    x11.XSendEvent(dpy, int(window), 0, 0, ctypes.byref(ev))
    x11.XFlush(dpy)
    x11.XCloseDisplay(dpy)


def cli(display, *args):
    return subprocess.Popen([sys.executable, "-m", "pneumanip", *args], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "DISPLAY": display, "PYTHONPATH": str(ROOT)})


@pytest.mark.slow
@xvfb
def test_cli_viewer_run_prints_the_same_metrics_as_without_it(display):
    with cli(display, "run", "gantry", "--viewer", "--speed", "4", "--duration", "0.5", "--json") as p:
        out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    seen = json.loads(out)
    plain = run(get_scene("gantry"), duration_s=0.5).summary()  # the command's JSON is this (tests/cli/test_cli.py)
    for key in ("duration_s", "steps", "air_consumption_nl", "axes", "warnings"):
        assert seen[key] == plain[key], key
    assert "stopped_early" not in seen


@pytest.mark.slow
@xvfb
def test_cli_window_is_drawn_and_closing_it_stops_the_run_with_its_metrics(display):
    p = cli(display, "run", "gantry", "--duration", "600", "--json", "--no-progress", "--viewer")
    try:
        window = find_window(display)
        image = screenshot_when_drawn(display, window)
        close_window(display, window)
        out, err = p.communicate(timeout=120)
    finally:
        p.kill()
        p.communicate()
    assert_scene_drawn(image)
    assert p.returncode == 0, err
    summary = json.loads(out)
    assert summary["stopped_early"] is True and 0 < summary["duration_s"] < 600
    assert "the viewer's window was closed at" in err and "the metrics are those of what ran" in err
    assert "Traceback" not in err and "Segmentation" not in err


@pytest.mark.slow
@xvfb
def test_space_in_the_window_pauses_the_run_and_the_run_is_unchanged(display, monkeypatch):
    """In this process: a thread presses the space bar in the real window (xdotool, through the X server),
    reads the run's simulated time while paused, and presses it again."""
    monkeypatch.setenv("DISPLAY", display)
    scene = get_scene("gantry")
    viewer = LiveViewer(1.0)
    box, times, report = {}, [], {}
    keep = _final_state(box)
    start = threading.Event()

    def watch(sim, t):
        times.append(t)
        if t >= 0.05:
            start.set()
        return keep(sim, t) and viewer(sim, t)

    def presser():
        if not start.wait(timeout=300):
            return
        window = find_window(display)
        _x(display, "windowfocus", "--sync", window)
        _x(display, "key", "space")
        for _ in range(200):  # the key reaches the viewer's thread, then the next frame waits
            if viewer.paused:
                break
            time.sleep(0.01)
        report["paused"] = viewer.paused
        time.sleep(0.5)
        report["t_paused"] = times[-1]
        report["image"] = screenshot_when_drawn(display, window)
        time.sleep(0.5)
        report["t_still"] = times[-1]
        report["frames_paused"] = viewer.frames
        time.sleep(0.2)
        report["frames_later"] = viewer.frames
        _x(display, "key", "space")

    thread = threading.Thread(target=presser, daemon=True)
    thread.start()
    try:
        seen = run(scene, duration_s=1.5, controller="servo", trajectory=True, watch=watch)
    finally:
        viewer.close()
        thread.join(timeout=60)
        import glfw

        glfw.terminate()  # let go of the display before Xvfb stops (Xlib ends a process that loses its display)
    assert report.get("paused"), report
    assert report["t_paused"] == report["t_still"] < 1.5  # simulated time stood still
    assert report["frames_later"] > report["frames_paused"]  # and the window stayed live
    assert_scene_drawn(report["image"])
    assert not seen.stopped_early and seen.duration_s == pytest.approx(1.5)
    plain_box = {}
    plain = run(scene, duration_s=1.5, controller="servo", trajectory=True, watch=_final_state(plain_box))
    assert np.array_equal(plain.position, seen.position)
    for a, b in zip(plain_box["state"], box["state"], strict=True):
        assert np.array_equal(a, b)
