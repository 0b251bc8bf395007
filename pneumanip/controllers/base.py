"""What every axis controller shares: sensing, the valve's current map, the DAC.

An axis controller runs every control period on ``nsim`` simulations at once.
It sees what a microcontroller sees: encoder counts (and, where fitted,
pressure readings) in, valve commands out (DAC codes for a proportional
valve, -1/0/1 for an on/off valve), written into ``sim.layer.cmd``.
"""

import numpy as np

from pneumanip.actuators import _kernel as K
from pneumanip.actuators.sensors import Encoder, PressureSensor, gaussian
from pneumanip.actuators.valves import ProportionalValve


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
        import mujoco

        self.sim = sim
        self.j = sim.layer.index(drive)
        self.drive = sim.layer.drives[self.j]
        jid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if jid < 0:
            from pneumanip.errors import ConfigError

            raise ConfigError(f"joint {joint!r} not in the model")
        self.qi = int(sim.model.jnt_qposadr[jid])
        self.encoder, self.pressure = encoder, pressure
        self.seeds = np.asarray(seeds, dtype=np.uint64)
        self.channel = channel
        self._noise = np.zeros((sim.nsim, 3))
        self.counter = 0

    def sample(self) -> None:
        """Draw this sample's noise (call once per control period, before reading)."""
        self.counter += 1
        gaussian(self.seeds, self.counter, self.channel, self._noise)

    def position(self) -> np.ndarray:
        """``(nsim,)`` encoder reading: whole counts times the resolution."""
        x = self.sim.qpos[:, self.qi]
        e = self.encoder
        if e.noise_m:
            x = x + e.noise_m * self._noise[:, 0]
        return np.floor(x / e.resolution_m + 0.5) * e.resolution_m

    def pressures(self) -> np.ndarray:
        """``(nsim, 2)`` chamber pressure readings (A, B), Pa absolute."""
        s = self.sim.layer.S[:, self.j]
        p = s[:, [K.PA, K.PB]]
        ps = self.pressure
        if ps.noise_pa:
            p = p + ps.noise_pa * self._noise[:, 1:3]
        return np.round(p / ps.resolution_pa) * ps.resolution_pa

    def write(self, cmd: np.ndarray) -> None:
        """Set this axis' valve command for every simulation."""
        self.sim.layer.cmd[:, self.j] = cmd


def opening_to_code(u: np.ndarray, valve: ProportionalValve, *, deadband_compensation: bool = True) -> np.ndarray:
    """DAC codes for signed valve demands ``u`` in mA of opening (``u > 0`` opens towards A).

    With dead-band compensation the demand starts at the edge of the closed zone
    (``z2 - u`` towards A, ``z3 - u`` towards B), so the smallest demand already
    opens the valve; without it the demand is taken from the zone's centre and
    must first cross the dead band (the seed's 500-600 mA).
    """
    z1, z2, z3, z4 = valve.zones_ma
    if deadband_compensation:
        i = np.where(u > 0, z2 - u, np.where(u < 0, z3 - u, valve.null_ma))
    else:
        i = valve.null_ma - u
    return valve.code(np.clip(i, 0.0, valve.full_scale_ma))
