"""A recording rendered in rerun's own viewer, headless: the README's pictures and the check that they read.

:func:`renderer_missing` says why no picture can be made here (or None); :class:`HeadlessViewer`
starts ``rerun --headless`` on a free port, opens a recording and takes screenshots of the whole
window or of one view, tab by tab. The viewer needs a Vulkan driver; without a GPU, Mesa's software
rasteriser does (Debian, Ubuntu: ``apt-get install mesa-vulkan-drivers``).
"""

from __future__ import annotations

import io
import os
import shutil
import socket
import sys
import time
from pathlib import Path

import numpy as np
import rerun as rr

VULKAN_ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")
INSTALL_HINT = "apt-get install mesa-vulkan-drivers (a software Vulkan driver)"


def rerun_executable() -> str | None:
    """The ``rerun`` binary of this interpreter's environment, else the one on PATH."""
    for name in ("rerun", "rerun.exe"):
        exe = Path(sys.executable).with_name(name)
        if exe.exists():
            return str(exe)
    return shutil.which("rerun")


def renderer_missing() -> str | None:
    """Why rerun's viewer cannot render here (no ``rerun`` binary, no Vulkan driver), or None."""
    if rerun_executable() is None:
        return "no rerun executable (pip install rerun-sdk)"
    listed = [p for var in ("VK_ICD_FILENAMES", "VK_DRIVER_FILES") for p in os.environ.get(var, "").split(os.pathsep)
              if p and Path(p).is_file()]
    found = listed or [p for d in VULKAN_ICD_DIRS if Path(d).is_dir() for p in Path(d).glob("*.json")]
    if not found:
        return f"no Vulkan driver for rerun's viewer: {INSTALL_HINT}"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rgb(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.array(Image.open(io.BytesIO(png)).convert("RGB"))


class HeadlessViewer:
    """``rerun --headless`` at ``size`` (logical pixels), for ``with``: opened, screenshot, closed.

    Args:
      size: the window's ``(width, height)``.
      settle_s: how long to let the viewer paint after loading or changing tab (a software
        rasteriser is slow), s.
    """

    def __init__(self, size=(1600, 900), *, settle_s: float = 1.5):
        self.size, self.settle_s = tuple(size), settle_s
        self._viewer = None

    def __enter__(self) -> HeadlessViewer:
        missing = renderer_missing()
        if missing:
            raise RuntimeError(missing)
        w, h = self.size
        self._viewer = rr.Viewer.spawn(headless=True, port=_free_port(), hide_welcome_screen=True,
                                       executable_path=rerun_executable(), extra_args=["--window-size", f"{w}x{h}"])
        return self

    def __exit__(self, *exc) -> None:
        if self._viewer is not None:
            self._viewer.quit()
            self._viewer = None

    def open(self, rrd, timeout_s: float = 60.0) -> None:
        """Open ``rrd`` and wait until it is loaded and its blueprint's views are on screen."""
        self._viewer.open(str(Path(rrd).resolve()))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            state = self._viewer.get_state()
            if not state.loading and state.views:
                break
            time.sleep(0.2)
        else:
            raise TimeoutError(f"the viewer did not load {rrd} within {timeout_s:g} s")
        time.sleep(self.settle_s)

    def _tabs(self):
        """``(entity, container)`` of the blueprint's Tabs container (the right-hand column)."""
        bp = self._viewer.get_blueprint().blueprint
        for entity, value in bp.items():
            c = value.get("ContainerBlueprint", {})
            if c.get("container_kind") == "Tabs":
                return entity, c, bp
        raise LookupError("the blueprint has no tabs")

    def tab_names(self) -> list[str]:
        """The names of the tabs, in order."""
        _, tabs, bp = self._tabs()
        names = []
        for ref in tabs["contents"]:  # "container/<id>" or "view/<id>", stored under "/container/<id>" ...
            value = bp.get("/" + ref, {})
            part = value.get("ContainerBlueprint") or value.get("ViewBlueprint") or {}
            names.append(part.get("display_name", ref))
        return names

    def show_tab(self, name: str) -> None:
        """Make tab ``name`` the active one."""
        entity, tabs, _ = self._tabs()
        k = self.tab_names().index(name)
        self._viewer.set_blueprint({entity: {"ContainerBlueprint": {"active_tab": tabs["contents"][k]}}},
                                   of="recording", mode="partial")
        time.sleep(self.settle_s)

    def views(self, tab: str | None = None) -> list[tuple[str, str, object]]:
        """``(name, class, id)`` of every view, or of those in tab ``tab`` (shown with :meth:`show_tab`)."""
        views = [(v.name, v.view_class, v.view_id) for v in self._viewer.get_state().views if v.visible]
        if tab is None:
            return views
        _, tabs, bp = self._tabs()
        inside = set()

        def walk(ref):
            if ref.startswith("view/"):
                inside.add(ref.removeprefix("view/"))
            for child in bp.get("/" + ref, {}).get("ContainerBlueprint", {}).get("contents", []):
                walk(child)

        walk(tabs["contents"][self.tab_names().index(tab)])
        return [v for v in views if str(v[2]) in inside]

    def screenshot(self, view_id=None) -> np.ndarray:
        """The window (or one view on screen) as ``(height, width, 3)`` RGB."""
        return _rgb(self._viewer.take_screenshot(view_id))

    def save(self, path, view_id=None) -> None:
        """Write the window (or one view) to a PNG at ``path``."""
        from PIL import Image

        Image.fromarray(self.screenshot(view_id)).save(path)


def machine_fraction(image: np.ndarray, floor_rgb) -> tuple[float, float, float]:
    """How much of a 3D view the machine takes: ``(area, height, width)`` fractions of the view.

    Background is the colour of the view's top-left corner, floor the floor's colour; the rest,
    opened by 5 pixels (grid lines and stray pixels go), is the machine. Height and width are those
    of the box around the middle 98 % of the machine's pixels.
    """
    im = image.astype(int)
    background = np.all(np.abs(im - im[2, 2]) <= 6, axis=-1)
    floor = np.all(np.abs(im - np.asarray(floor_rgb, int)[:3]) <= 12, axis=-1)
    mask = _open(~(background | floor), 2)
    if not mask.any():
        return 0.0, 0.0, 0.0
    ys, xs = np.nonzero(mask)
    (y0, y1), (x0, x1) = np.percentile(ys, [1, 99]), np.percentile(xs, [1, 99])
    return float(mask.mean()), float((y1 - y0) / im.shape[0]), float((x1 - x0) / im.shape[1])


def drawn_pixels(image: np.ndarray) -> int:
    """Coloured pixels of a time-series view: its lines (the grid, axes and text are grey)."""
    im = image.astype(int)
    return int(np.sum(im.max(-1) - im.min(-1) >= 80))


def drawn_columns(image: np.ndarray, rgb, tol: int = 40) -> float:
    """The fraction of a view's columns holding a pixel of colour ``rgb`` (each channel within ``tol``).

    How far across the view a line of that colour is in sight.
    """
    near = np.all(np.abs(image.astype(int) - np.asarray(rgb, int)[:3]) <= tol, axis=-1)
    return float(near.any(axis=0).mean())


def _open(mask: np.ndarray, r: int) -> np.ndarray:
    shifts = [(dy, dx) for dy in range(-r, r + 1) for dx in range(-r, r + 1)]
    eroded = mask.copy()
    for dy, dx in shifts:
        eroded &= np.roll(mask, (dy, dx), (0, 1))
    opened = eroded.copy()
    for dy, dx in shifts:
        opened |= np.roll(eroded, (dy, dx), (0, 1))
    return opened


__all__ = ["HeadlessViewer", "drawn_columns", "drawn_pixels", "machine_fraction", "renderer_missing",
           "rerun_executable"]
