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

import numpy as np

from pneumanip.errors import ConfigError
from pneumanip.sweep.results import HEADER, scan_results

FIXED = ("index", "seed", "failed", "error", "air_consumption_nl", "warnings")
"""The columns every sweep table has (besides the varied parameters and the metrics)."""
METADATA_KEY = HEADER.encode()
"""The Parquet schema metadata key holding the header, as JSON."""


def _latest(records: list[dict]) -> list[dict]:
    """One record per run index, the last written, by index."""
    latest = {r["index"]: r for r in records}
    return [latest[i] for i in sorted(latest)]


class _Names:
    """The table's columns, found from the header and the records: varied paths, then each axis' metrics."""

    def __init__(self, header: dict | None):
        self.varied = list((header or {}).get("variations") or {})
        self.metrics: dict[tuple[str, str], None] = {}  # ordered, as first seen

    def see(self, rec: dict) -> None:
        for p in rec.get("params", {}):
            if p not in self.varied:
                self.varied.append(p)
        for axis, values in (rec.get("axes") or {}).items():
            for m in values:
                self.metrics.setdefault((axis, m), None)

    def after(self, header: dict | None) -> _Names:
        """These names with ``header``'s varied paths first, in its order."""
        out = _Names(header)
        out.varied += [p for p in self.varied if p not in out.varied]
        out.metrics = self.metrics
        return out

    def names(self) -> list[str]:
        names = [*FIXED[:2], *self.varied, *FIXED[2:5], *(f"{a}.{m}" for a, m in self.metrics), FIXED[5]]
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise ConfigError(f"sweep table: column {twice[0]!r} is both a varied parameter and a metric or run "
                              "field; rename the axis or the parameter")
        return names


KINDS = {"index": "int", "seed": "int", "failed": "bool", "error": "str", "warnings": "int"}
"""Each fixed column's kind; every other column is a float."""


class _Rows:
    """Columns of runs being gathered, one value per run per column."""

    def __init__(self, names: _Names):
        self.names = names.names()
        self.varied, self.metrics = list(names.varied), list(names.metrics)
        self.cols: dict[str, list] = {n: [] for n in self.names}

    def __len__(self) -> int:
        return len(self.cols["index"])

    def add(self, r: dict) -> None:
        c, params, axes = self.cols, r.get("params", {}), r.get("axes") or {}
        nan = float("nan")
        c["index"].append(int(r["index"]))
        c["seed"].append(int(r["seed"]))
        for p in self.varied:
            v = params.get(p)
            c[p].append(nan if v is None else float(v))
        c["failed"].append(bool(r.get("failed", False)))
        c["error"].append(None if r.get("error") is None else str(r["error"]))
        v = r.get("air_consumption_nl")
        c["air_consumption_nl"].append(nan if v is None else float(v))
        for a, m in self.metrics:
            v = axes.get(a, {}).get(m)
            c[f"{a}.{m}"].append(nan if v is None else float(v))
        c["warnings"].append(len(r.get("warnings") or ()))

    def schema(self, header: dict | None):
        import pyarrow as pa

        types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
        return pa.schema([pa.field(n, types[KINDS.get(n, "float")]) for n in self.names],
                         metadata={METADATA_KEY: json.dumps(header).encode()})

    def take(self, schema):
        """The gathered runs as a pyarrow Table of ``schema``; the columns start empty again."""
        import pyarrow as pa

        t = pa.table({f.name: pa.array(self.cols[f.name], type=f.type) for f in schema}, schema=schema)
        self.cols = {n: [] for n in self.names}
        return t


def columns(header: dict | None, records: list[dict]) -> tuple[dict[str, list], dict[str, str]]:
    """The table's columns (name -> values, one per run, by index) and each column's kind (int, float, bool, str).

    Raises:
      ConfigError: a metric column's name is also a varied parameter's.
    """
    rows = _rows(header, records)
    return rows.cols, {n: KINDS.get(n, "float") for n in rows.names}


def _rows(header: dict | None, records: list[dict]) -> _Rows:
    """The runs' rows (each index once, its last record), their columns named after all of them."""
    names = _Names(header)
    runs = _latest(records)
    for r in runs:
        names.see(r)
    rows = _Rows(names)
    for r in runs:
        rows.add(r)
    return rows


def _pandas():
    try:
        import pandas
    except ImportError:
        raise ConfigError("pneumanip.sweep.runner.load needs pandas: install the data extra (pip install "
                          "'pneumanip[data]')") from None
    return pandas


def frame(header: dict | None, records: list[dict]):
    """The runs as a pandas DataFrame (module docstring), ``attrs["header"]`` the header."""
    _pandas()
    df = table(header, records).to_pandas()  # by pyarrow, as a Parquet file reads back: the same dtypes
    df.attrs["header"] = header
    return df


def table(header: dict | None, records: list[dict]):
    """The runs as a pyarrow Table, one row per run by index, the header in its schema metadata."""
    rows = _rows(header, records)
    return rows.take(rows.schema(header))


ROW_GROUP = 16384
"""Runs per Parquet row group: the runs held in memory at once while a results file is converted."""


def _convert(results: str, emit, *, what: str | None = None):
    """Read the results file ``results`` into tables of at most :data:`ROW_GROUP` runs, each given to ``emit``
    (``emit(schema, table)``), in the file's order, each run's last line only. Two passes over the file,
    neither keeping its records: the first finds each run's last line and the columns."""
    last = [np.full(1024, -1, dtype=np.int64)]  # by run index: the ordinal of its last line (8 bytes a run)
    count = [0]
    names = _Names(None)

    def first(rec):
        i = rec["index"]
        if i >= len(last[0]):
            last[0] = np.concatenate([last[0], np.full(max(i + 1, 2 * len(last[0])) - len(last[0]), -1)])
        last[0][i] = count[0]
        count[0] += 1
        names.see(rec)

    header = scan_results(results, first, what=what)
    rows = _Rows(names.after(header))
    schema = rows.schema(header)
    seen = [0]

    def second(rec):
        if last[0][rec["index"]] == seen[0]:
            rows.add(rec)
            if len(rows) >= ROW_GROUP:
                emit(schema, rows.take(schema))
        seen[0] += 1

    scan_results(results, second, what=what)
    emit(schema, rows.take(schema))
    return header


def write_parquet(path, results: str) -> None:
    """Write the runs of the results file ``results`` (JSON lines) to ``path`` as Parquet.

    The runs are written :data:`ROW_GROUP` at a time (memory stays bounded whatever the sweep's size), in
    the file's order: a sweep's own is by index, unless it was resumed out of order or ran on Ray (then
    sort by ``index``; :func:`load` does). Written atomically: a file of the same name is replaced whole.
    """
    import pyarrow.parquet as pq

    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    writer = []

    def emit(schema, t):
        if not writer:
            writer.append(pq.ParquetWriter(tmp, schema))
        writer[0].write_table(t)

    try:
        try:
            _convert(results, emit)
        finally:
            if writer:
                writer[0].close()
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _by_index(df):
    if not df["index"].is_monotonic_increasing:
        df = df.sort_values("index", kind="stable", ignore_index=True)
    return df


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
            df = _by_index(pq.read_table(path).to_pandas())
            header = read_parquet_header(path)
        except (OSError, ValueError) as exc:  # pyarrow's errors derive from these
            raise ConfigError(f"sweep.load {path}: cannot read it as Parquet ({str(exc).splitlines()[0]})") from None
        df.attrs["header"] = header
        return df
    import pyarrow as pa

    tables = []
    try:
        header = _convert(os.fspath(path), lambda schema, t: tables.append(t), what=f"sweep.load {path}")
    except OSError as exc:
        raise ConfigError(f"sweep.load {path}: cannot read it ({exc.strerror or exc})") from None
    df = _by_index(pa.concat_tables(tables).to_pandas())
    df.attrs["header"] = header
    return df


OPTIONAL = ("error", "warnings", "axes", "air_consumption_nl")
"""The record fields a JSON line has only where the run has one; a Parquet of nested records, one schema for all
its runs, holds None where a run has none."""


def records_from_rows(rows: list[dict]) -> list[dict]:
    """Run records (``{"index", "seed", "params", "axes", ...}``, as in the JSON lines) from a flat table's rows;
    rows that are records already (a Parquet of nested records) pass through, less the :data:`OPTIONAL` fields
    they hold as None."""
    out = []
    for row in rows:
        if "axes" in row or not any("." in k for k in row):
            out.append({k: v for k, v in row.items() if v is not None or k not in OPTIONAL})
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
