"""What the arm controllers share: designs per target and drive, and the numbers their compiled law reads.

The simulations of a batch may carry different drives (``io.drives``, e.g. a sweep of the
supply pressure). An :class:`ArmController` takes each simulation's flow law
(:meth:`~pneumanip.actuators.flow_inverse.FlowLaw.from_drives`) and valve, and makes one design
per target and drive, shared by the simulations whose drives are equal in all a design reads
(:func:`design_drive`: everything but the dry friction). So a simulation runs as it would in a
batch of its drive alone. The law itself, the integral action and the valve output included, is
:mod:`pneumanip.controllers.arm.law`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pneumanip.actuators.drive import PneumaticDrive
from pneumanip.actuators.flow_inverse import FlowLaw
from pneumanip.actuators.friction import Friction
from pneumanip.controllers.arm.law import geometry_row, law_numbers
from pneumanip.controllers.arm.model import actuator_gear
from pneumanip.controllers.base import AxisIO, Controller, valve_table

if TYPE_CHECKING:
    from pneumanip.controllers.arm.params import ArmLQRParams


def design_drive(drive: PneumaticDrive) -> PneumaticDrive:
    """What of ``drive`` a design reads: all but the dry friction (the linearisation drops it too)."""
    return drive.replace(friction=Friction(viscous_n_s_m=drive.friction.viscous_n_s_m))


def _unique(items) -> tuple[list, np.ndarray]:
    """``(distinct items, (n,) index of each item among them)``, in order of first appearance."""
    seen: dict = {}
    ids = np.array([seen.setdefault(x, len(seen)) for x in items], dtype=np.int64)
    return list(seen), ids


class ArmController(Controller):
    """What the arm controllers share: the per-target and per-drive designs, the compiled law's numbers.

    A subclass sets ``nk`` (its gain's length) and :meth:`design_at`, whose result has the gain
    ``K``; :meth:`reset` designs for every new ``(target, drive)`` and fills ``K`` ``(nsim, nk)``.

    Args:
      params: the weights and the integral action (:class:`~pneumanip.controllers.arm.params.ArmLQRParams`).
      io: the arm's sensors and valve.
      period_s: the control period, s.
      joint: the hinge.
    """

    nk: int

    def __init__(self, params: ArmLQRParams, io: AxisIO, period_s: float, *, joint: str):
        self.params, self.io, self.period_s, self.joint = params, io, float(period_s), joint
        self.axes = (io.axis,)
        self.sim = io.sim
        self.drives = io.drives
        self.lever_m = actuator_gear(self.sim.model, self.drives[0])
        self.flow = FlowLaw.from_drives(self.drives, self.lever_m)
        # what the compiled laws read (pneumanip.controllers.arm.law): a row per simulation
        self.g = law_numbers(params, self.period_s, self.lever_m)
        self.geo = np.array([geometry_row(d) for d in self.drives])
        self.vt = np.array([valve_table(d.valve) for d in self.drives])
        drives, drive_ids = _unique(self.drives)
        self._design_drives, design_ids = _unique(design_drive(d) for d in drives)
        self._design_ids = design_ids[drive_ids]  # (nsim,) each simulation's design drive
        self._designs: dict[tuple[float, PneumaticDrive], object] = {}

    def _groups(self, target: np.ndarray):
        """``[(index array, (target, drive))]``: the simulations sharing a target and a design drive share a design."""
        keys, ids = _unique(zip(target.tolist(), self._design_ids.tolist(), strict=True))
        return [(np.nonzero(ids == k)[0], (r, self._design_drives[j])) for k, (r, j) in enumerate(keys)]

    def reset(self, start: np.ndarray, target: np.ndarray) -> None:
        """Start a move from ``start`` to ``target``, both ``(nsim,)`` rad."""
        self.start = np.asarray(start, dtype=float).copy()
        self.target = np.asarray(target, dtype=float).copy()
        n = self.target.shape[0]
        self.w = np.zeros(n)
        self.u = np.zeros(n)
        self.s = np.zeros(n)
        self.saturated = np.zeros(n)  # 1.0 where the last period's demand was past full opening
        # the encoder's filtered difference (used by every estimator for the velocity or as a fallback)
        self.v = np.zeros(n)
        self.x_prev = self.start.copy()
        self.groups = self._groups(self.target)
        self.K = np.zeros((n, self.nk))
        for idx, key in self.groups:
            if key not in self._designs:
                self._designs[key] = self.design_at(*key)
            self.K[idx] = np.asarray(self._designs[key].K, dtype=float).ravel()[: self.nk]

    def design_at(self, angle_rad: float, drive: PneumaticDrive):
        """The design for target ``angle_rad`` with ``drive`` (a :func:`design_drive`)."""
        raise NotImplementedError

    def signals(self) -> dict[str, np.ndarray]:
        """Per-simulation signals for logging."""
        return {"demand_pa_s": self.u, "opening": self.s, "integral_rad": self.w,
                "saturated": self.saturated.copy()}
