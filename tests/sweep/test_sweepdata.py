"""A sweep's runs as a flat table: ``pneumanip.sweep.runner.load`` and ``pneumanip sweep --out runs.parquet``.

Oracles: the JSON lines parsed by hand (values, row count), the sweep's plan drawn again (the varied
columns), pyarrow's own reading of the Parquet file, and a sweep resumed from half its runs against the
same sweep run whole (runs do not depend on how they are chunked).
"""

import json
import math
import re
import sys

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from pneumanip.cli import main
from pneumanip.errors import ConfigError
from pneumanip.plots.read import read_sweep
from pneumanip.scenes import get_scene
from pneumanip.sweep import runner as sw
from pneumanip.sweep.table import columns, frame

N = 6
VARY = {"payload_kg": "uniform:23kg:60kg", "drives.x.supply_gauge_pa": "uniform:5bar:7bar"}
ARGS = ["sweep", "gantry", "--n", str(N), "--seed", "3", "--duration", "0.05", "--chunk", "4", "--no-progress",
        *(a for p, d in VARY.items() for a in ("--vary", f"{p}={d}"))]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweepdata")
    assert main([*ARGS, "--out", str(d / "runs.parquet")]) == 0
    return d


def _by_hand(path):
    lines = path.read_text().splitlines()
    return json.loads(lines[0]), [json.loads(x) for x in lines[1:]]


def test_load_equals_the_json_lines_parsed_by_hand(swept):
    df = sw.load(swept / "runs.jsonl")
    header, recs = _by_hand(swept / "runs.jsonl")
    assert len(df) == len(recs) == N
    assert df.attrs["header"] == header
    recs = sorted(recs, key=lambda r: r["index"])
    assert df["index"].tolist() == list(range(N))
    assert df["seed"].tolist() == [r["seed"] for r in recs]
    scene = get_scene("gantry")
    vary = {p: sw.Distribution.parse(d) for p, d in VARY.items()}
    planned = sw.plan(scene, N, vary, 3)  # drawn again: the values the runs were planned with
    for p in VARY:
        assert df[p].tolist() == [planned[i]["params"][p] for i in range(N)]
    assert df["failed"].tolist() == [r["failed"] for r in recs]
    assert df["warnings"].tolist() == [len(r.get("warnings", [])) for r in recs]
    assert df["air_consumption_nl"].tolist() == [r["air_consumption_nl"] for r in recs]
    for axis in ("x", "y", "z", "rot", "grip"):
        for metric in ("steady_state_error", "settling_time_s", "overshoot", "final"):
            want = [r["axes"][axis][metric] for r in recs]
            got = df[f"{axis}.{metric}"].tolist()
            assert [None if math.isnan(g) else g for g in got] == want
    assert sw.load(swept / "runs.jsonl").shape[1] == 2 + len(VARY) + 3 + 5 * 4 + 1


def test_the_parquet_reads_back_with_pyarrow_as_load_of_the_json_lines(swept):
    table = pq.read_table(swept / "runs.parquet")
    pd.testing.assert_frame_equal(table.to_pandas(), sw.load(swept / "runs.jsonl"))
    header, _ = _by_hand(swept / "runs.jsonl")
    assert json.loads(table.schema.metadata[b"pneumanip_results"]) == header  # the same provenance
    assert sw.load(swept / "runs.parquet").attrs["header"] == header


def test_plot_reads_the_flat_parquet_as_the_json_lines(swept):
    flat, lines = read_sweep(swept / "runs.parquet"), read_sweep(swept / "runs.jsonl")
    assert [r["axes"] for r in flat] == [r["axes"] for r in lines]
    assert [r["params"] for r in flat] == [r["params"] for r in lines]


def test_resume_then_parquet_equals_the_sweep_run_whole(swept, tmp_path):
    head, recs = _by_hand(swept / "runs.jsonl")
    part = tmp_path / "runs.jsonl"  # a sweep stopped after its first chunk: header and four runs
    part.write_text("".join(json.dumps(x) + "\n" for x in [head, *recs[:4]]))
    assert main([*ARGS, "--out", str(tmp_path / "runs.parquet"), "--resume"]) == 0
    pd.testing.assert_frame_equal(sw.load(tmp_path / "runs.parquet"), sw.load(swept / "runs.parquet"))
    assert len(_by_hand(part)[1]) == N  # the JSON lines hold every run too


@pytest.mark.parametrize("out, message", [
    ("runs.csv", r"--out .*runs\.csv: a sweep writes JSON lines \(\.jsonl, \.json, \.ndjson\) or Parquet "
                 r"\(\.parquet, with the JSON lines beside it\), got '\.csv'$"),
    ("runs.parquet", r"--out .*runs\.parquet exists; pass --resume to continue its sweep \(from .*runs\.jsonl\)"),
])
def test_bad_out_one_line_exit_2_nothing_written(out, message, tmp_path, capsys):
    (tmp_path / "runs.parquet").write_bytes(b"")
    assert main([*ARGS, "--out", str(tmp_path / out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert re.search(message, err.strip()), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.parquet"]


def test_a_failed_run_and_a_run_written_twice():
    recs = [{"index": 0, "seed": 5, "params": {"payload_kg": 30.0}, "failed": True, "error": "ray task failed"},
            {"index": 1, "seed": 6, "params": {"payload_kg": 40.0}, "failed": False, "air_consumption_nl": 1.5,
             "axes": {"x": {"steady_state_error": 1e-4, "settling_time_s": None, "overshoot": 0.0, "final": 0.2}},
             "warnings": ["axis x never settled", "x"]},
            {"index": 0, "seed": 5, "params": {"payload_kg": 30.0}, "failed": True, "error": "diverged at t = 1 s"}]
    df = frame(None, recs)
    assert df["index"].tolist() == [0, 1]  # the run written twice: its last line
    assert df["error"].tolist()[0] == "diverged at t = 1 s" and pd.isna(df["error"][1])
    assert df["failed"].tolist() == [True, False]
    assert np.isnan(df["x.steady_state_error"][0]) and df["x.steady_state_error"][1] == 1e-4
    assert np.isnan(df["x.settling_time_s"][1])  # never settled
    assert df["warnings"].tolist() == [0, 2]
    with pytest.raises(ConfigError, match=r"column 'x\.final' is both a varied parameter and a metric"):
        columns(None, [{**recs[1], "params": {"x.final": 1.0}}])


def test_a_parquet_of_nested_records_reads_back_as_the_json_lines(tmp_path):
    """Records with and without an error, warnings, axes and air (a failed run, a run that warned, one that did
    not) in one Parquet of nested records, whose schema fills the fields a run lacks with None: read as written."""
    import pyarrow as pa

    axes = {"x": {"steady_state_error": 1e-4, "settling_time_s": None, "overshoot": 0.0, "final": 0.2}}
    recs = [{"index": 0, "seed": 5, "params": {"payload_kg": 30.0}, "failed": True, "error": "diverged at t = 1 s"},
            {"index": 1, "seed": 6, "params": {"payload_kg": 40.0}, "failed": False, "air_consumption_nl": 1.5,
             "axes": axes, "warnings": ["axis x never settled"]},
            {"index": 2, "seed": 7, "params": {"payload_kg": 50.0}, "failed": False, "air_consumption_nl": 1.25,
             "axes": axes}]
    pq.write_table(pa.Table.from_struct_array(pa.array(recs)), tmp_path / "runs.parquet")  # every record's fields
    assert pq.read_table(tmp_path / "runs.parquet").to_pylist()[2]["warnings"] is None  # what the schema holds
    assert read_sweep(tmp_path / "runs.parquet") == recs


def test_load_without_pandas_names_the_extra(swept, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ConfigError, match=r"needs pandas: install the data extra \(pip install 'pneumanip\[data\]'\)"):
        sw.load(swept / "runs.jsonl")


def test_out_of_order_runs_stream_in_row_groups_and_load_by_index(tmp_path, monkeypatch):
    """A Ray sweep's file (runs out of order, one lost and run again) converted two runs at a time equals the
    in-memory table of the same records."""
    import pneumanip.sweep.table as sd

    def rec(i, **kw):
        return {"index": i, "seed": 10 + i, "params": {"payload_kg": 20.0 + i}, "failed": False,
                "air_consumption_nl": 0.5 * i, "axes": {"x": {"steady_state_error": 1e-5 * i, "settling_time_s": 0.1,
                                                              "overshoot": 0.0, "final": 0.3}}, **kw}

    recs = [rec(3), rec(1), {"index": 0, "seed": 10, "params": {"payload_kg": 20.0}, "failed": True,
                             "error": "ray task failed: lost"}, rec(4), rec(2), rec(0)]
    path = tmp_path / "runs.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in recs))
    monkeypatch.setattr(sd, "ROW_GROUP", 2)
    sd.write_parquet(tmp_path / "runs.parquet", str(path))
    assert pq.ParquetFile(tmp_path / "runs.parquet").metadata.num_row_groups >= 3
    want = frame(None, recs)
    assert want["index"].tolist() == [0, 1, 2, 3, 4] and not want["failed"].any()
    pd.testing.assert_frame_equal(sw.load(path), want)
    pd.testing.assert_frame_equal(sw.load(tmp_path / "runs.parquet"), want)
