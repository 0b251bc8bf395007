"""What every axis controller shares: sensing, the valve's current map, the DAC.

An axis controller runs every control period on ``nsim`` simulations at once.
It sees what a microcontroller sees: encoder counts (and, where fitted,
pressure readings) in, valve commands out (DAC codes for a proportional
valve, -1/0/1 for an on/off valve), written into ``sim.layer.cmd``. The
per-period work is compiled (numba) so a controller costs about a
microsecond, not the tens a chain of small numpy calls would.
"""

import math

import mujoco
import numpy as np
from numba import njit

from pneumanip.actuators import _kernel as K
from pneumanip.actuators.sensors import Encoder, PressureSensor, gaussian
from pneumanip.actuators.valves import ProportionalValve
from pneumanip.errors import ConfigError


class AxisIO:
    """One axis' sensors and valve, bound to a simulation.

    Args:
      sim: the Simulation.
      drive: name of the drive.
      joint: name of the joint the encoder reads.
      encoder: the encoder (its resolution in the joint's unit: m or rad).
      pressure: the pressure sensors on both chambers, or None.
      seeds: ``(nsim,)`` noise seeds.
      channel: first noise channel of this axis (distinct per axis).
    """

    def __init__(self, sim, drive: str, joint: str, encoder: Encoder, pressure: PressureSensor | None,
                 seeds: np.ndarray, channel: int):
        self.sim = sim
        self.j = sim.layer.index(drive)
        self.drive = sim.layer.drives[self.j]
        jid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if jid < 0:
            raise ConfigError(f"joint {joint!r} not in the model")
        self.qi = int(sim.model.jnt_qposadr[jid])
        self.encoder, self.pressure = encoder, pressure
        self.seeds = np.asarray(seeds, dtype=np.uint64)
        self.channel = channel
        self.noise = np.zeros((sim.nsim, 3))
        self.counter = 0

    def sample(self) -> None:
        """Draw this period's sensor noise, if any sensor is noisy."""
        self.counter += 1
        if self.encoder.noise_m or (self.pressure is not None and self.pressure.noise_pa):
            gaussian(self.seeds, self.counter, self.channel, self.noise)

    def position(self) -> np.ndarray:
        """``(nsim,)`` encoder reading: whole counts times the resolution."""
        x = self.sim.qpos[:, self.qi] + self.encoder.noise_m * self.noise[:, 0]
        return quantise(x, self.encoder.resolution_m)

    def pressures(self) -> np.ndarray:
        """``(nsim, 2)`` chamber pressure readings (A, B), Pa absolute."""
        p = self.sim.layer.S[:, self.j][:, [K.PA, K.PB]] + self.pressure.noise_pa * self.noise[:, 1:3]
        return quantise(p, self.pressure.resolution_pa)

    def write(self, cmd: np.ndarray) -> None:
        """Set this axis' valve command for every simulation."""
        self.sim.layer.cmd[:, self.j] = cmd


def quantise(x, step):
    """``x`` rounded to whole multiples of ``step``."""
    return np.floor(np.asarray(x) / step + 0.5) * step


def valve_table(valve: ProportionalValve) -> np.ndarray:
    """The valve's numbers a compiled controller needs: z1..z4, null, full scale, levels."""
    return np.array([*valve.zones_ma, valve.null_ma, valve.full_scale_ma, float(valve.levels)])


@njit(cache=True, inline="always")
def demand_to_code(u, vt, deadband_compensation):
    """DAC code for a signed demand ``u`` (mA of opening, ``u > 0`` towards A); see :func:`opening_to_code`."""
    if deadband_compensation:
        if u > 0.0:
            i = vt[1] - u
        elif u < 0.0:
            i = vt[2] - u
        else:
            i = vt[4]
    else:
        i = vt[4] - u
    i = min(max(i, 0.0), vt[5])
    return min(max(math.floor(i / vt[5] * vt[6] + 0.5), 0.0), vt[6])


def opening_to_code(u: np.ndarray, valve: ProportionalValve, *, deadband_compensation: bool = True) -> np.ndarray:
    """DAC codes for signed valve demands ``u`` in mA of opening (``u > 0`` opens towards A).

    With dead-band compensation the demand starts at the edge of the closed zone
    (``z2 - u`` towards A, ``z3 - u`` towards B), so the smallest demand already
    opens the valve; without it the demand is taken from the zone's centre and
    must first cross the dead band (the seed's 500-600 mA).
    """
    vt = valve_table(valve)
    u = np.asarray(u, dtype=float)
    return np.vectorize(lambda x: demand_to_code(x, vt, deadband_compensation))(u)
