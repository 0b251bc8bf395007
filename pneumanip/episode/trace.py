"""Trajectory export: one CSV row per control period, the format a rig's log is brought in.

Columns: ``t_s``; per axis ``<axis>`` (its position, SI: m or rad) and ``<axis>_cmd`` (the
valve command applied from that instant: a DAC code, or -1/0/1); per drive ``<drive>_p_a_pa``,
``<drive>_p_b_pa`` (absolute) and, for a proportional valve, ``<drive>_current_ma`` (the
solenoid current, dither included, under the row's command); for a drive with a flow sensor in line A
``<drive>_flow_a_in_lpm`` and ``<drive>_flow_a_out_lpm`` (its normal l/min: the mean over the period up to
the row's time, through the sensor's lag; each the positive part), and with a reservoir
``<drive>_supply_gauge_pa`` (the reservoir's gauge pressure). Every other column of a row is at the row's
time: the chambers are brought to the positions' instant (:meth:`PneumaticLayer.state_at`).
Lines starting with ``#`` say how the file was made, then
what the run was (``# run: scene=gantry controller=servo seed=0``) and, per axis, its unit, drive,
target and settling band (``# axis x: unit=m drive=x target=0.225 band=0.0003``, SI), which
``pneumanip plot`` reads. Rows are written as the run goes (bounded memory); an interrupted run
keeps every finished row.
"""

import math

import numpy as np

from pneumanip.actuators.air import P_ATM
from pneumanip.actuators.columns import STATE_COLUMNS
from pneumanip.actuators.valves import PROPORTIONAL


class TraceWriter:
    """A recorder for :func:`pneumanip.episode.loop.run` that writes simulation ``sim_index``'s trace to ``path``.

    Args:
      path: the CSV file (written anew).
      provenance: ``#`` lines at the top (how the file was made), without the ``#``.
      sim_index: which simulation of a batch.
    """

    def __init__(self, path: str, *, provenance: list[str] = (), sim_index: int = 0):
        self.path, self.provenance, self.i = path, list(provenance), sim_index
        self._f = None

    def start(self, *, scene, sim, axes, target=None, controller=None, seed=None, **_):
        layer = self.layer = sim.layer
        self.sim = sim
        self.axes = axes
        self.qidx = [sim.qpos_index(a.joint) for a in axes]
        self.jdrive = [layer.index(a.drive) for a in axes]
        self.prop = [n for n, d in zip(layer.names, layer.drives, strict=True) if d.valve.kind == PROPORTIONAL]
        self.jprop = [layer.index(n) for n in self.prop]
        head = ["t_s"] + [c for a in axes for c in (a.name, f"{a.name}_cmd")]
        head += [c for d in layer.names for c in (f"{d}_p_a_pa", f"{d}_p_b_pa")]
        drives = layer.drives_per_sim[self.i]
        self.flow = [(j, d) for j, d in enumerate(drives) if d.flow_sensor_a.enabled]
        self.res = [j for j, d in enumerate(drives) if d.reservoir.enabled]
        head += [f"{d.name}_flow_a_{k}_lpm" for _, d in self.flow for k in ("in", "out")]
        head += [f"{layer.names[j]}_supply_gauge_pa" for j in self.res]
        head += [f"{d}_current_ma" for d in self.prop]
        self._cum = self._lag = None
        self._f = open(self.path, "w", buffering=1 << 16)
        for line in self.provenance:
            self._f.write(f"# {line}\n")
        self._f.write(f"# run: scene={scene.name} controller={controller} seed={seed}\n")
        for k, a in enumerate(axes):
            r = "" if target is None else f" target={float(target[self.i][k])!r}"
            self._f.write(f"# axis {a.name}: unit={a.unit} drive={a.drive}{r} band={float(a.band)!r}\n")
        self._f.write(",".join(head) + "\n")
        self._row = self._sample(sim.time)

    def _sample(self, t: float) -> list[float]:
        """Time, positions, chamber pressures, flows and reservoir pressures at ``t``, the simulation's present
        instant."""
        i, L, sim = self.i, self.layer, self.sim
        pos, vel = (sim.qpos, sim.qvel) if L.joint_mode else (sim.alen, sim.avel)
        S = L.state_at(t, pos, vel)[i]
        row = [t] + [float(sim.qpos[i, q]) for q in self.qidx]
        row += [float(S[j, STATE_COLUMNS[n]]) for j in range(L.ndrive) for n in ("p_a_pa", "p_b_pa")]
        cum = [(t, float(S[j, STATE_COLUMNS["inflow_a_kg"]])) for j, _ in self.flow]
        lag = self._lag or [0.0] * len(cum)
        for k, ((_, d), (t1, m1), (t0, m0)) in enumerate(zip(self.flow, cum, self._cum or cum, strict=True)):
            fs = d.flow_sensor_a
            q = float(fs.lpm((m1 - m0) / (t1 - t0))) if t1 > t0 else 0.0
            # the sensor's lag, exact for a flow held over the period
            gain = 1.0 - math.exp(-(t1 - t0) / fs.time_constant_s) if fs.time_constant_s > 0 else 1.0
            lag[k] += gain * (q - lag[k])
            row += [max(lag[k], 0.0), max(-lag[k], 0.0)]
        self._cum, self._lag = cum, lag
        row += [float(S[j, STATE_COLUMNS["reservoir_pa"]]) - P_ATM for j in self.res]
        return row

    def _write(self, row: list[float], cmd: np.ndarray) -> None:
        """``row`` with the command applied from its time and the solenoid currents that command makes then."""
        na = len(self.axes)
        cells = [repr(row[0])]
        for k in range(na):
            cells += [repr(row[1 + k]), _cmd(cmd[self.jdrive[k]])]
        cells += [repr(x) for x in row[1 + na:]]
        for j in self.jprop:
            v = self.layer.drives_per_sim[self.i][j].valve
            code = np.clip(np.floor(cmd[j] + 0.5), 0, v.levels)  # as the layer reads the command
            cells.append(repr(float(v.current_at(code, row[0]))))
        self._f.write(",".join(cells) + "\n")

    def log(self, *, sim, t, **_):
        """Called after each control period: the row of the period's start, with the command applied over it."""
        self._write(self._row, sim.layer.cmd[self.i])
        self._row = self._sample(t)

    def close(self):
        if self._f is not None:
            self._write(self._row, self.layer.cmd[self.i])  # the last instant, its command held
            self._f.close()
            self._f = None


def _cmd(c: float) -> str:
    return str(int(c)) if math.isfinite(c) and c == int(c) else repr(float(c))


class Recorders:
    """Several recorders as one: each gets every call, in order."""

    def __init__(self, *recorders):
        self.recorders = [r for r in recorders if r is not None]

    def start(self, **kw):
        for r in self.recorders:
            r.start(**kw)

    def log(self, **kw):
        for r in self.recorders:
            r.log(**kw)

    def close(self):
        for r in self.recorders:
            r.close()
