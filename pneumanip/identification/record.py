"""A recorded move of one axis, read and checked: the ``--trace`` CSV format (``t_s``, ``<axis>``,
``<axis>_cmd`` and, where recorded, ``<drive>_p_a_pa``, ``<drive>_p_b_pa``, the flows of a sensor in line A
``<drive>_flow_a_in_lpm``, ``<drive>_flow_a_out_lpm`` and the supply ``<drive>_supply_gauge_pa``; SI units but
l/min; any sample rate)."""

import dataclasses

import numpy as np

from pneumanip._csv import number_rows, rows
from pneumanip.controllers.replay import check_commands
from pneumanip.errors import ConfigError, quote
from pneumanip.scenes.base import Scene


@dataclasses.dataclass(frozen=True)
class Data:
    """A recorded move of one axis: ``t`` ``(n,)`` s from its first sample (the record's clock read ``t0``
    there), ``x`` ``(n,)`` position, ``p`` ``(n, 2)`` Pa or None, ``cmd`` ``(n,)`` the valve command, ``flow``
    ``(n, 2)`` l/min into and out of A or None, ``supply`` ``(n,)`` gauge Pa or None."""

    path: str
    axis: str
    drive: str
    t: np.ndarray
    x: np.ndarray
    p: np.ndarray | None
    cmd: np.ndarray | None = None
    t0: float = 0.0
    flow: np.ndarray | None = None
    supply: np.ndarray | None = None

    def write_commands(self, path: str) -> None:
        """The record's command column as a commands file (``--commands``): a row where it changes."""
        keep = np.concatenate([[True], self.cmd[1:] != self.cmd[:-1]])
        rows = "".join(f"{float(t)!r},{int(c) if c == int(c) else float(c)!r}\n"
                       for t, c in zip(self.t[keep], self.cmd[keep], strict=True))
        with open(path, "w") as f:
            f.write(f"t_s,{self.axis}\n" + rows)


def read_data(path: str, scene: Scene, axis: str | None = None) -> Data:
    """Read and check a recording (module docstring); one line naming what is wrong otherwise."""
    axis = axis or scene.main_axis
    a = scene.axis(axis)
    stream = rows(path, "--data")
    first = next(stream, None)
    head = [h.strip() for h in first[1]] if first else []
    need = ["t_s", axis, f"{axis}_cmd"]
    missing = [c for c in need if c not in head]
    if first and missing:
        axes = sorted({h.removesuffix("_cmd") for h in head if h.endswith("_cmd")})
        raise ConfigError(f"--data {path}: no column {missing[0]!r} for axis {axis!r}"
                          + (f" (the file has axes: {', '.join(quote(a)[1:-1] for a in axes[:20])})" if axes else ""))
    values = number_rows(stream, head, f"--data {path}", lambda n, i, r: f"--data {path}: data row {n} has "
                         f"{len(r)} values; the header names {len(head)}")
    if not values:
        raise ConfigError(f"--data {path}: no samples (a header t_s,{axis},{axis}_cmd,... and one row per sample)")
    data = np.frombuffer(values, dtype=float).reshape(-1, len(head))
    if not np.all(np.isfinite(data)):
        i, k = np.argwhere(~np.isfinite(data))[0]
        raise ConfigError(f"--data {path}: line {i + 2}, column {quote(head[k])} is not finite")
    t = data[:, head.index("t_s")]
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise ConfigError(f"--data {path}: time must increase; line {i + 3} has t_s = {t[i + 1]:g} after {t[i]:g}")
    check_commands(path, axis, data[:, head.index(f"{axis}_cmd")], scene.tree()["drives"][a.drive].valve)
    cols = [f"{a.drive}_p_a_pa", f"{a.drive}_p_b_pa"]
    p = data[:, [head.index(c) for c in cols]] if all(c in head for c in cols) else None
    if p is not None and np.any(p < 0):
        i, c = np.argwhere(p < 0)[0]
        raise ConfigError(f"--data {path}: data row {i + 1}, column {cols[c]!r} is {p[i, c]:g} Pa: pressures are "
                          "absolute, in Pa (allowed: 0 and above)")
    fcols = [f"{a.drive}_flow_a_in_lpm", f"{a.drive}_flow_a_out_lpm"]
    flow = data[:, [head.index(c) for c in fcols]] if all(c in head for c in fcols) else None
    scol = f"{a.drive}_supply_gauge_pa"
    supply = data[:, head.index(scol)] if scol in head else None
    return Data(path, axis, a.drive, t - t[0], data[:, head.index(axis)], p, data[:, head.index(f"{axis}_cmd")],
                float(t[0]), flow, supply)


__all__ = ["Data", "read_data"]
