"""Values that would silently mean something else are refused, in one line, with nothing written:
empty values, a directory for a file, --address without Ray, a name given twice, non-ASCII digits."""

import os
import re

import pytest
from conftest import cli, one_line

from pneumanip.cli import main

REFUSED = [
    (["run", "gantry", "--rrd", ""], r"--rrd needs a value, got an empty one"),
    (["run", "gantry", "--trace", " "], r"--trace needs a value, got an empty one"),
    (["run", "gantry", "--params", ""], r"--params needs a value, got an empty one"),
    (["run", "gantry", "--controller", ""], r"--controller needs a value, got an empty one"),
    (["run", "gantry", "--duration", ""], r"--duration needs a value, got an empty one"),
    (["run", ""], r"scene needs a value, got an empty one"),
    (["sweep", "gantry", "--n", "2", "--out", ""], r"--out needs a value, got an empty one"),
    (["tune", "gantry", "--controller", "servo", "--out", ""], r"--out needs a value, got an empty one"),
    (["tune", "gantry", "--controller", "servo", "--band", ""], r"--band needs a value, got an empty one"),
    (["run", "gantry", "--rrd", "newdir/"], r"--rrd newdir/: names a directory; give a file name, e.g. newdir/run.rrd"),
    (["run", "gantry", "--trace", "."], r"--trace \.: names a directory; give a file name, e.g. \./trace.csv"),
    (["sweep", "gantry", "--n", "2", "--out", "newdir/"], r"--out newdir/: names a directory"),
    (["sweep", "gantry", "--n", "2", "--address", "head:6379"], r"--address names a Ray cluster: it takes --executor ray"),
    (["run", "gantry", "--target", "x=100mm", "--target", "x=200mm"], r"--target x is given twice \(x=100mm, x=200mm\); give it once"),
    (["run", "gantry", "--start", "x=0", "--start", "x=1mm"], r"--start x is given twice"),
    (["run", "gantry", "--set", "payload_kg=40kg", "--set", "payload_kg=50kg"], r"--set payload_kg is given twice \(payload_kg=40kg, payload_kg=50kg\)"),
    (["sweep", "gantry", "--n", "2", "--vary", "payload_kg=uniform:30:40", "--vary", "payload_kg=uniform:40:50"], r"--vary payload_kg is given twice"),
    (["sweep", "gantry", "--n", "2", "--set", "payload_kg=40", "--vary", "payload_kg=uniform:40:50"], r"payload_kg is both --set and --vary; give one"),
    (["sweep", "gantry", "--n", "١٢"], r"argument --n: invalid int value: '١٢'"),
    (["sweep", "gantry", "--n", "1_000"], r"argument --n: invalid int value: '1_000'"),
    (["sweep", "gantry", "--n", "2", "--chunk", "２"], r"argument --chunk: invalid int value"),
    (["run", "gantry", "--seed", "١"], r"argument --seed: invalid int value: '١'"),
    (["tune", "gantry", "--controller", "servo", "--budget", "٢٠"], r"argument --budget: invalid int value"),
    (["run", "gantry", "--target", "x=١٢mm"], r"--target x: cannot read '١٢mm' as a number with a unit"),
    (["run", "gantry", "--set", "payload_kg=４０"], r"payload_kg: cannot read '４０' as a number with a unit"),
    (["run", "gantry", "--duration", "²"], r"--duration: cannot read '²' as a number"),
]


@pytest.mark.parametrize("argv, message", REFUSED, ids=[" ".join(a) for a, _ in REFUSED])
def test_a_value_that_would_mean_something_else_is_refused(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    line = one_line(captured.err)
    assert re.search(message, line), line
    assert captured.out == "" and os.listdir(tmp_path) == []  # nothing written


def test_an_empty_recording_name_is_refused_by_the_command(tmp_path):
    p = cli("run", "gantry", "--rrd", "", cwd=tmp_path)
    assert p.returncode == 2
    assert one_line(p.stderr) == "pneumanip: error: --rrd needs a value, got an empty one"
    assert os.listdir(tmp_path) == []
