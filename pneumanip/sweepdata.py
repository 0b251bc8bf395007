"""A sweep's runs as one flat table: a pandas DataFrame (:func:`load`) and a Parquet file (:func:`write_parquet`).

One row per run, by index (a run written twice, e.g. lost by an executor and run again: its last line),
with the columns:

========================  ==============================================================================
``index``, ``seed``        the run's index in the plan and its seed
``<path>``                 each varied parameter, named by its ``--set`` path, SI value (``payload_kg``)
``failed``, ``error``      whether the simulation failed, and what (missing, NaN, when it did not)
``air_consumption_nl``     the air drawn, normal litres
``<axis>.<metric>``        each axis' ``steady_state_error``, ``settling_time_s`` (NaN: never settled),
                           ``overshoot`` and ``final``, in the axis' unit (``x.settling_time_s``)
``warnings``               how many warnings the run had (their texts stay in the JSON lines)
========================  ==============================================================================

A failed run's metrics are NaN. The results file's header (how the sweep was made) is the frame's
``attrs["header"]`` and, as JSON, the Parquet file's schema metadata under ``pneumanip_results``. The JSON
lines stay the source of truth (appended as runs finish, read by ``--resume``); the Parquet file is
written from them at the end. Parquet needs only pyarrow (a dependency, through rerun-sdk); the frame
needs pandas (the ``data`` extra).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from pneumanip.errors import ConfigError
from pneumanip.results import HEADER, read_results

FIXED = ("index", "seed", "failed", "error", "air_consumption_nl", "warnings")
"""The columns every sweep table has (besides the varied parameters and the metrics)."""
METADATA_KEY = HEADER.encode()
"""The Parquet schema metadata key holding the header, as JSON."""


def _latest(records: list[dict]) -> list[dict]:
    """One record per run index, the last written, by index."""
    latest = {r["index"]: r for r in records}
    return [latest[i] for i in sorted(latest)]


def columns(header: dict | None, records: list[dict]) -> tuple[dict[str, list], dict[str, str]]:
    """The table's columns (name -> values, one per run) and each column's kind (int, float, bool, str).

    Raises:
      ConfigError: a metric column's name is also a varied parameter's.
    """
    runs = _latest(records)
    varied = list((header or {}).get("variations") or {})
    for r in runs:
        varied += [p for p in r.get("params", {}) if p not in varied]
    metrics: list[tuple[str, str]] = []
    for r in runs:
        for axis, values in (r.get("axes") or {}).items():
            metrics += [(axis, m) for m in values if (axis, m) not in metrics]
    names = [*FIXED[:2], *varied, *FIXED[2:5], *(f"{a}.{m}" for a, m in metrics), FIXED[5]]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError(f"sweep table: column {twice[0]!r} is both a varied parameter and a metric or run field; "
                          "rename the axis or the parameter")

    def number(value):
        return float("nan") if value is None else float(value)

    cols: dict[str, list] = {"index": [int(r["index"]) for r in runs], "seed": [int(r["seed"]) for r in runs]}
    for p in varied:
        cols[p] = [number(r.get("params", {}).get(p)) for r in runs]
    cols["failed"] = [bool(r.get("failed", False)) for r in runs]
    cols["error"] = [None if r.get("error") is None else str(r["error"]) for r in runs]
    cols["air_consumption_nl"] = [number(r.get("air_consumption_nl")) for r in runs]
    for a, m in metrics:
        cols[f"{a}.{m}"] = [number((r.get("axes") or {}).get(a, {}).get(m)) for r in runs]
    cols["warnings"] = [len(r.get("warnings") or []) for r in runs]
    kinds = {n: "float" for n in cols}
    kinds.update(index="int", seed="int", failed="bool", error="str", warnings="int")
    return cols, kinds


def _pandas():
    try:
        import pandas
    except ImportError:
        raise ConfigError("pneumanip.sweep.load needs pandas: install the data extra (pip install "
                          "'pneumanip[data]')") from None
    return pandas


def frame(header: dict | None, records: list[dict]):
    """The runs as a pandas DataFrame (module docstring), ``attrs["header"]`` the header."""
    _pandas()
    df = table(header, records).to_pandas()  # by pyarrow, as a Parquet file reads back: the same dtypes
    df.attrs["header"] = header
    return df


def table(header: dict | None, records: list[dict]):
    """The runs as a pyarrow Table, the header in its schema metadata."""
    import pyarrow as pa

    cols, kinds = columns(header, records)
    types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
    schema = pa.schema([pa.field(n, types[kinds[n]]) for n in cols],
                       metadata={METADATA_KEY: json.dumps(header).encode()})
    return pa.table({n: pa.array(v, type=types[kinds[n]]) for n, v in cols.items()}, schema=schema)


def write_parquet(path, header: dict | None, records: list[dict]) -> None:
    """Write the runs to ``path`` as Parquet, atomically (a file of the same name is replaced whole)."""
    import pyarrow.parquet as pq

    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table(header, records), tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_parquet_header(path) -> dict | None:
    """The header a sweep's Parquet file carries (None if it carries none)."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    return json.loads(meta[METADATA_KEY]) if METADATA_KEY in meta else None


def load(path):
    """A sweep's runs as a flat pandas DataFrame, one row per run (columns: module docstring).

    ``path``: the sweep's JSON lines (``--out runs.jsonl``; a torn last line is not a run) or its
    Parquet file (``--out runs.parquet``). The header is ``attrs["header"]`` (None for a file written
    before headers).

    Raises:
      ConfigError: pandas is missing (the ``data`` extra), the file cannot be read, or a line is not a run.
    """
    _pandas()
    path = Path(os.fspath(path))
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        try:
            df = pq.read_table(path).to_pandas()
            header = read_parquet_header(path)
        except (OSError, ValueError) as exc:  # pyarrow's errors derive from these
            raise ConfigError(f"sweep.load {path}: cannot read it as Parquet ({str(exc).splitlines()[0]})") from None
        df.attrs["header"] = header
        return df
    try:
        header, records = read_results(os.fspath(path), what=f"sweep.load {path}")
    except OSError as exc:
        raise ConfigError(f"sweep.load {path}: cannot read it ({exc.strerror or exc})") from None
    return frame(header, records)


def records_from_rows(rows: list[dict]) -> list[dict]:
    """Run records (``{"index", "seed", "params", "axes", ...}``, as in the JSON lines) from a flat table's rows;
    rows that are records already (a Parquet of nested records) pass through."""
    out = []
    for row in rows:
        if "axes" in row or not any("." in k for k in row):
            out.append(row)
            continue
        rec = {"index": row.get("index"), "seed": row.get("seed"), "failed": bool(row.get("failed")),
               "params": {}, "axes": {}}
        for k, v in row.items():
            if k in FIXED:
                continue
            axis, dot, metric = k.partition(".")
            if dot and metric in ("steady_state_error", "settling_time_s", "overshoot", "final"):
                rec["axes"].setdefault(axis, {})[metric] = None if v is None or v != v else v  # NaN: none
            else:
                rec["params"][k] = v
        air = row.get("air_consumption_nl")
        if air is not None and air == air:
            rec["air_consumption_nl"] = air
        if row.get("error") is not None:
            rec["error"] = row["error"]
        if rec["failed"]:
            rec.pop("axes")
        out.append(rec)
    return out


__all__ = ["FIXED", "columns", "frame", "load", "read_parquet_header", "records_from_rows", "table",
           "write_parquet"]
