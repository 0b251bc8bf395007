"""The shipped scene files (examples/lift, examples/arm) run, sweep and record through the CLI and settle.

Oracles: the band and the metrics' own definitions (the final error inside the band, every run of a
sweep settled); for the lift, statics in closed form: at rest the chambers hold the load,
``(p_A - p_atm) A_A - (p_B - p_atm) A_B = m g`` within the seals' breakaway, with the areas from
the data sheet's bore and rod and ``m g`` from MuJoCo's own compiled masses and gravity.
"""

import csv
import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pneumanip.cli import main

EXAMPLES = Path(__file__).parents[2] / "examples"
LIFT = EXAMPLES / "lift" / "lift.toml"
ARM = EXAMPLES / "arm" / "arm.toml"
P_ATM = 101325.0


def _trace(path: Path) -> dict[str, np.ndarray]:
    rows = [r for r in path.read_text().splitlines() if not r.startswith("#")]
    reader = csv.DictReader(rows)
    data = list(reader)
    return {k: np.array([float(r[k]) for r in data]) for k in reader.fieldnames}


def _run(args, capsys) -> tuple[dict, str]:
    code = main([*args, "--json", "--no-progress"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out), out.err


def test_the_lift_settles_and_its_chambers_hold_m_g_at_rest(tmp_path, capsys):
    summary, err = _run(["run", str(LIFT), "--trace", str(tmp_path / "lift.csv"), "--rrd", str(tmp_path / "l.rrd")],
                        capsys)
    m = summary["axes"]["lift"]
    assert "warning" not in err.lower() and summary["warnings"] == []
    assert m["settling_time_s"] is not None and m["steady_state_error"] <= m["settling_band"] == 0.3e-3
    assert (tmp_path / "l.rrd").stat().st_size > 0
    tr = _trace(tmp_path / "lift.csv")
    last = tr["t_s"] >= tr["t_s"][-1] - 0.1
    assert np.ptp(tr["lift"][last]) <= 20e-6  # at rest: within one encoder count over the last 0.1 s
    model = mujoco.MjModel.from_xml_path(str(LIFT.parent / "lift.xml"))
    weight = model.body_subtreemass[model.body("carriage").id] * -model.opt.gravity[2]
    area_a = math.pi * 0.032**2 / 4  # ISO 15552, 32 mm bore, 12 mm rod
    area_b = area_a - math.pi * 0.012**2 / 4
    force = (tr["lift_p_a_pa"][-1] - P_ATM) * area_a - (tr["lift_p_b_pa"][-1] - P_ATM) * area_b
    assert weight == pytest.approx(15 * 9.81)
    assert abs(force - weight) <= 24.0, (force, weight)  # the seals' breakaway (lift.toml)
    assert force > 0.5 * weight  # the air carries it, not the end stop


def test_the_arm_settles_both_joints_and_records(tmp_path, capsys):
    summary, err = _run(["run", str(ARM), "--rrd", str(tmp_path / "arm.rrd")], capsys)
    assert "warning" not in err.lower() and summary["warnings"] == []
    for joint, target in (("shoulder", 30.0), ("elbow", -45.0)):
        m = summary["axes"][joint]
        assert m["target"] == pytest.approx(math.radians(target))
        assert m["settling_time_s"] is not None and m["steady_state_error"] <= m["settling_band"]
        assert m["settling_band"] == pytest.approx(math.radians(0.1))
    assert (tmp_path / "arm.rrd").stat().st_size > 0


@pytest.mark.slow
@pytest.mark.parametrize("example, vary, band", [
    (LIFT, ["drives.lift.supply_gauge_pa=uniform:5bar:7bar", "friction_scale=uniform:0.5:1.5"], 0.3e-3),
    (ARM, ["drives.shoulder.supply_gauge_pa=uniform:5bar:7bar", "friction_scale=uniform:0.5:1.5"], math.radians(0.1)),
], ids=["lift", "arm"])
def test_a_four_run_sweep_of_the_example_settles_every_run(example, vary, band, tmp_path, capsys):
    out = tmp_path / "runs.jsonl"
    args = ["sweep", str(example), "--n", "4", "--out", str(out), "--no-progress"]
    for v in vary:
        args += ["--vary", v]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "warning" not in err.lower() and "unsettled" not in err.lower()
    runs = [json.loads(line) for line in out.read_text().splitlines()]
    runs = [r for r in runs if "axes" in r]
    assert len(runs) == 4 and len({r["params"]["friction_scale"] for r in runs}) == 4  # four different plants
    for r in runs:
        assert not r["failed"]
        for m in r["axes"].values():
            assert m["settling_time_s"] is not None and m["steady_state_error"] <= band, r


@pytest.mark.parametrize("controller", ["lqr-observer", "lqr-nonlinear"])
def test_smoke_the_arms_other_controllers_run_from_the_file(controller, capsys):
    """Every controller the arm's file lists runs from it (the observer's parameters are the defaults there);
    within 2 s neither settles to 0.1 deg (measured 0.19 / 0.12 deg and 0.05 / 0.11 deg: README.md)."""
    summary, _ = _run(["run", str(ARM), "--controller", controller, "--duration", "0.3"], capsys)
    assert summary["controller"] == controller and abs(summary["axes"]["shoulder"]["final"]) > 0.01  # it moved
