"""Reading what ``pneumanip plot`` draws: a run's step response from a recording or a trace, a sweep's runs."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np

from pneumanip.errors import ConfigError


@dataclasses.dataclass
class Step:
    """One axis of one run, SI units, as read from a recording or a trace.

    Attributes:
      source: the file's name.
      title: what ran (``gantry / servo / seed 0``), or "".
      axis, unit, drive: the axis, its unit (``m``, ``rad``, or "" when the file does not say) and its drive.
      t, position: ``(n,)`` times (s) and positions.
      target, band: the move's target and the settling band, or None when the file does not say.
      p_a, p_b: ``(n,)`` absolute chamber pressures (Pa), or None.
      valve, valve_label: ``(n,)`` the valve current (mA) or command, and what it is; or None.
    """

    source: str
    title: str
    axis: str
    unit: str
    drive: str | None
    t: np.ndarray
    position: np.ndarray
    target: float | None
    band: float | None
    p_a: np.ndarray | None = None
    p_b: np.ndarray | None = None
    valve: np.ndarray | None = None
    valve_label: str = ""


def _as_list(value) -> list:
    return list(value) if isinstance(value, (list, tuple)) else [value]


def _main_axis(scene: str | None, names: list[str]) -> str:
    from pneumanip.scenes import get_scene

    try:
        main = get_scene(scene).main_axis if scene else None
    except ConfigError:
        main = None
    return main if main in names else names[0]


def _pick(axis: str | None, names: list[str], scene: str | None, source) -> str:
    if axis is None:
        return _main_axis(scene, names)
    if axis not in names:
        raise ConfigError(f"plot {source}: no axis {axis!r} (axes: {', '.join(names)})")
    return axis


def read_step_rrd(path, axis: str | None = None) -> Step:
    """The step response of ``axis`` (default: the scene's main axis) from a pneumanip recording; one without its
    footer (a killed run's, or one still being written) up to its last complete chunk, said in one line where
    rerun would say it in three."""
    import sys
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        step = _read_step_rrd(path, axis)
    for w in caught:
        if "no footer" not in str(w.message):
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    if any("no footer" in str(w.message) for w in caught):
        print(f"pneumanip: warning: plot {path}: the recording has no footer (cut short, or still being written): "
              "drawn up to its last complete chunk", file=sys.stderr)
    return step


def _read_step_rrd(path, axis: str | None) -> Step:
    from pneumanip.recording import read_entity_paths, read_properties, read_scalars

    try:
        entities = set(read_entity_paths(path))
        info = read_properties(path, "run")
    except (OSError, ValueError, RuntimeError) as exc:  # rerun's reader raises RuntimeError for a non-RRD file
        raise ConfigError(f"plot {path}: not a pneumanip recording ({str(exc).splitlines()[0]})") from None
    names = [str(a) for a in _as_list(info.get("axes", []))]
    if not names:
        raise ConfigError(f"plot {path}: the recording names no axes")
    a = _pick(axis, names, info.get("scene"), path)
    k = names.index(a)
    units = _as_list(info.get("units", [""] * len(names)))
    targets = _as_list(info.get("targets", [None] * len(names)))
    bands = _as_list(info.get("bands", [None] * len(names)))
    drives = _as_list(info.get("drives", names))
    drive = str(drives[k])
    t, x = read_scalars(path, f"axes/{a}/position")

    def series(entity):
        return read_scalars(path, entity)[1] if entity in entities else None

    current, command = f"drives/{drive}/current_ma", f"drives/{drive}/command"
    valve = series(current) if current in entities else series(command)
    return Step(
        source=Path(path).name,
        title=f"{info.get('scene', '')} / {info.get('controller', '')} / seed {info.get('seed')}",
        axis=a, unit=str(units[k]), drive=drive, t=t, position=x,
        target=None if targets[k] is None else float(targets[k]), band=None if bands[k] is None else float(bands[k]),
        p_a=series(f"drives/{drive}/pressure_a"), p_b=series(f"drives/{drive}/pressure_b"), valve=valve,
        valve_label="valve current (mA)" if current in entities else "valve command (-1, 0, +1)",
    )


def _comment_fields(text: str) -> dict:
    return dict(item.split("=", 1) for item in text.split() if "=" in item)


def read_step_csv(path, axis: str | None = None) -> Step:
    """The step response of ``axis`` from a trace (``pneumanip run --trace``): its ``# run`` and ``# axis`` lines
    give the target, band and unit; without them the position alone is drawn, as logged."""
    run_info, axes_info, rows = {}, {}, []
    try:
        with open(path, newline="") as f:
            for r in csv.reader(f):
                if not r:
                    continue
                if r[0].lstrip().startswith("#"):
                    line = ",".join(r).lstrip("# ").strip()
                    if line.startswith("run:"):
                        run_info = _comment_fields(line[4:])
                    elif line.startswith("axis ") and ":" in line:
                        name, _, rest = line[5:].partition(":")
                        axes_info[name.strip()] = _comment_fields(rest)
                    continue
                rows.append(r)
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"plot {path}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    if not rows or rows[0][0].strip() != "t_s":
        raise ConfigError(f"plot {path}: not a trace: the first column must be t_s")
    head = [h.strip() for h in rows[0]]
    names = [h for h in head[1:] if f"{h}_cmd" in head] or [h for h in head[1:] if not h.endswith(("_pa", "_ma"))][:1]
    if not names:
        raise ConfigError(f"plot {path}: no axis column")
    for n, r in enumerate(rows[1:], start=1):
        if len(r) != len(head):
            raise ConfigError(f"plot {path}: not a trace: its header names {len(head)} columns but data row {n} has "
                              f"{len(r)} (allowed: a header and rows of one width)")
    try:
        data = np.array(rows[1:], dtype=float)
    except ValueError:
        raise ConfigError(f"plot {path}: a value that is not a number (or a short row)") from None
    if data.ndim != 2 or len(data) < 2:
        raise ConfigError(f"plot {path}: fewer than two rows of data")
    a = _pick(axis, names, run_info.get("scene"), path)
    meta = axes_info.get(a, {})
    drive = meta.get("drive", a)

    def col(name):
        return data[:, head.index(name)] if name in head else None

    current = col(f"{drive}_current_ma")
    title = " / ".join(run_info[k] for k in ("scene", "controller") if k in run_info)
    return Step(
        source=Path(path).name, title=f"{title} / seed {run_info['seed']}" if "seed" in run_info else title,
        axis=a, unit=meta.get("unit", ""), drive=drive, t=data[:, 0], position=col(a),
        target=float(meta["target"]) if "target" in meta else None,
        band=float(meta["band"]) if "band" in meta else None,
        p_a=col(f"{drive}_p_a_pa"), p_b=col(f"{drive}_p_b_pa"),
        valve=current if current is not None else col(f"{a}_cmd"),
        valve_label="valve current (mA)" if current is not None else "valve command (DAC code, or -1, 0, +1)",
    )


def read_sweep(path) -> list[dict]:
    """The runs of a sweep's results file: JSON lines (a torn last line is skipped) or a parquet of the same."""
    path = Path(path)
    if path.suffix == ".parquet":
        try:
            import pyarrow.parquet as pq

            rows = pq.read_table(path).to_pylist()
        except Exception as exc:  # pyarrow raises its own types for a missing or bad file
            raise ConfigError(f"plot {path}: cannot read it as parquet ({str(exc).splitlines()[0]})") from None
        from pneumanip.sweep.table import records_from_rows

        runs = records_from_rows(rows)  # a sweep's flat table (--out runs.parquet), or nested records
    else:
        from pneumanip.sweep.results import HEADER, check_format

        runs = []
        try:
            with open(path) as f:
                for line in f:
                    try:
                        rec = json.loads(line)
                    except ValueError:
                        continue
                    if isinstance(rec, dict) and HEADER in rec:
                        check_format(rec, f"plot {path}")
                    elif isinstance(rec, dict):
                        runs.append(rec)
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"plot {path}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    runs = [r for r in runs if isinstance(r.get("axes"), dict) or r.get("failed")]
    if not runs:
        raise ConfigError(f"plot {path}: no sweep runs in it (expected a JSON object with \"axes\" a line)")
    latest = {r.get("index", k): r for k, r in enumerate(runs)}  # a re-run run: its last line
    return [latest[i] for i in sorted(latest)]


def sweep_scene(runs: list[dict], scene: str | None = None):
    """The scene a sweep ran (its axes' units and bands): ``scene``, or the one registered scene with its axes."""
    from pneumanip.scenes import get_scene, scene_names

    if scene is not None:
        return get_scene(scene)
    names = {a for r in runs if isinstance(r.get("axes"), dict) for a in r["axes"]}
    found = [get_scene(s) for s in scene_names() if {a.name for a in get_scene(s).axes} == names]
    if not found:
        raise ConfigError(f"no scene has the axes {', '.join(sorted(names))}: pass --scene")
    if len({tuple((a.name, a.unit, a.band) for a in s.axes) for s in found}) > 1:
        raise ConfigError(f"scenes {', '.join(s.name for s in found)} have these axes with other bands: pass --scene")
    return found[0]


__all__ = ["Step", "read_step_csv", "read_step_rrd", "read_sweep", "sweep_scene"]
