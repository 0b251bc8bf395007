"""Reading one record of the DSNU-20 stand (A. Voronin's thesis data, data11_1_<n>.mat).

Each file holds one MATLAB table ``data`` of one row; its cells are timetables (one ``Data``
column, a ``duration`` row time) or 1x1 tables of a setting. ``mat-io`` reads them as pandas
DataFrames (``pip install mat-io``). The data are fetched, never committed (README.md).
"""

import os
import sys
from pathlib import Path

import numpy as np

ENV = "PNEUMANIP_DSNU_DATA"
RUNS = (1, 2, 3)
SOURCE = ("github.com/xvoron/thesis, models/models_datastore/data11_1_{1,2,3}.mat (fault code 1100001, "
          "healthy); A. Voronin, Predictive maintenance of pneumatic pistons, MSc thesis, "
          "Brno University of Technology, 2021 (doc/latex/mt.pdf)")
SIGNALS = ("LeverPosition", "outValveWP", "outValveHP", "FlowExtrusion", "FlowContraction", "AirPressure")
SETTINGS = ("Settings.Load", "ThrottleValve1", "ThrottleValve2", "SmallDamper_upper", "SmallDamper_bottom",
            "LargeDamper_upper", "LargeDamper_bottom", "FaultCode", "Temp_Cylinder", "Temp_Ambient")


class RecordError(Exception):
    """A record that cannot be read as the stand's: the message is one line."""


def fail(msg: str) -> None:
    """Print ``msg`` as one line on stderr and exit 2."""
    print(f"{Path(sys.argv[0]).name}: {msg}", file=sys.stderr)
    raise SystemExit(2)


def data_dir(arg: str | None = None) -> Path:
    """The folder holding data11_1_{1,2,3}.mat: ``arg``, else ``$PNEUMANIP_DSNU_DATA``; one line and exit if absent."""
    d = arg or os.environ.get(ENV)
    if not d:
        fail(f"no data folder: pass it or set {ENV} to the folder holding data11_1_1.mat "
             "(how to fetch it: examples/dsnu-stand/README.md)")
    p = Path(d)
    missing = [f"data11_1_{i}.mat" for i in RUNS if not (p / f"data11_1_{i}.mat").is_file()]
    if missing:
        fail(f"{p}: no {', '.join(missing)} there (how to fetch them: examples/dsnu-stand/README.md)")
    return p


def _table(path: Path):
    try:
        import matio
    except ImportError:
        raise RecordError("reading the .mat files needs mat-io: pip install mat-io") from None
    try:
        doc = matio.load_from_mat(str(path))
    except Exception as exc:  # mat-io raises several kinds on a file that is not MAT
        raise RecordError(f"{path}: cannot read it as a MATLAB file ({type(exc).__name__}: {exc})") from None
    if "data" not in doc:
        raise RecordError(f"{path}: no variable 'data' (it has: {', '.join(doc) or 'none'})")
    tab = doc["data"]
    if not hasattr(tab, "columns") or len(tab) < 1:
        raise RecordError(f"{path}: 'data' is not a MATLAB table of one row (got {type(tab).__name__})")
    return tab


def _cell(path, tab, name):
    if name not in tab.columns:
        raise RecordError(f"{path}: the table 'data' has no variable {name!r} "
                          f"(it has: {', '.join(map(str, tab.columns))})")
    cell = tab[name].iloc[0]
    if not hasattr(cell, "iloc") or cell.shape[1] < 1 or len(cell) < 1:
        raise RecordError(f"{path}: data.{name} is not a timetable or table with a column")
    return cell


def load(path) -> dict:
    """One record: ``t`` (s), the signals of :data:`SIGNALS` as float arrays on ``t``, and the settings.

    Raises:
      RecordError: the file, and which variable is missing or malformed.
    """
    path = Path(path)
    tab = _table(path)
    out, t = {}, None
    for name in SIGNALS:
        cell = _cell(path, tab, name)
        idx = cell.index
        if not hasattr(idx, "total_seconds"):
            raise RecordError(f"{path}: data.{name} has no duration row times (a timetable expected)")
        ts = np.asarray(idx.total_seconds(), dtype=float)
        y = np.asarray(cell.iloc[:, 0], dtype=float)
        if t is None:
            t = ts
        elif ts.shape != t.shape or np.max(np.abs(ts - t)) > 1e-9:
            raise RecordError(f"{path}: data.{name} is not sampled at data.{SIGNALS[0]}'s times")
        if not np.all(np.isfinite(y)):
            raise RecordError(f"{path}: data.{name} has values that are not finite")
        out[name] = y
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise RecordError(f"{path}: the row times of data.{SIGNALS[0]} do not increase")
    out["t"] = t
    settings = {}
    for name in SETTINGS:
        if name in tab.columns:
            settings[name] = float(np.asarray(_cell(path, tab, name).iloc[0, 0], dtype=float))
    out["settings"] = settings
    return out


def command(rec: dict) -> np.ndarray:
    """The 5/2 valve's command per sample, +1 extend (coil WP: chamber A to supply), -1 retract (coil HP).

    The valve is bistable: with neither or both coils on it holds its last position (-1 at the start,
    where the stand rests at the bottom end).
    """
    wp, hp = rec["outValveWP"] > 0.5, rec["outValveHP"] > 0.5
    c = np.empty(wp.size)
    last = -1.0
    for i in range(wp.size):
        if wp[i] and not hp[i]:
            last = 1.0
        elif hp[i] and not wp[i]:
            last = -1.0
        c[i] = last
    return c


def switches(rec: dict) -> list[tuple[float, int, str]]:
    """``[(t, index, "extend"|"retract"), ...]``: the samples at which the command changes."""
    c = command(rec)
    k = np.nonzero(np.diff(c))[0] + 1
    return [(float(rec["t"][i]), int(i), "extend" if c[i] > 0 else "retract") for i in k]
