"""Sensors as the controller sees them: an incremental encoder and pressure sensors.

Encoder (the seed's X axis: 20 um accuracy, section 3.1)::

    counts = floor((x + n_e) / resolution)      position = counts * resolution

Pressure sensor::

    p_meas = round((p + n_p) / resolution) * resolution

with ``n_e, n_p`` zero-mean Gaussian noise of the stated standard deviation.
Noise is a counter-based hash of (simulation seed, sample, channel), so each
simulation's noise is the same whether it runs alone or in a batch.
"""

import dataclasses
import math

import numpy as np

from pneumanip._native.jit import njit
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class Encoder:
    """Incremental encoder.

    Attributes:
      resolution_m: one count; 20 um, the seed's encoder (section 3.1).
      noise_m: standard deviation of the position noise before quantisation;
        assumed 0 (an optical encoder's error is its quantisation).
    """

    resolution_m: float = 20e-6
    noise_m: float = 0.0

    def __post_init__(self):  # kept as floats: compiled code is compiled for the number types it is first given
        object.__setattr__(self, "resolution_m", v.in_range("Encoder", "resolution_m", self.resolution_m, 0.0, 0.1,
                                                            lo_open=True))
        object.__setattr__(self, "noise_m", v.nonnegative("Encoder", "noise_m", self.noise_m))


@dataclasses.dataclass(frozen=True)
class PressureSensor:
    """Piezoresistive pressure sensor with an ADC.

    Attributes:
      resolution_pa: one ADC step; assumed 10 bar / 4096 = 244 Pa (a 0-10 bar
        sensor such as Festo SPTW on a 12-bit input).
      noise_pa: standard deviation; assumed 500 Pa (0.05 % of 10 bar FS).
    """

    resolution_pa: float = 1e6 / 4096
    noise_pa: float = 500.0

    def __post_init__(self):  # kept as floats, as the encoder's
        object.__setattr__(self, "resolution_pa", v.positive("PressureSensor", "resolution_pa", self.resolution_pa))
        object.__setattr__(self, "noise_pa", v.nonnegative("PressureSensor", "noise_pa", self.noise_pa))


@njit(cache=True)
def quantise(x, step):
    """``x`` rounded to whole multiples of ``step`` (an encoder's counts, an ADC's steps); scalar or array."""
    return np.floor(x / step + 0.5) * step


@njit(cache=True)
def _splitmix(z):
    z = (z + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = ((z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = ((z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, any_layout=True)  # called from Python only (a controller's sample): compiled ahead
def gaussian(seeds, counter, channel, out):
    """Fill ``out (nsim x nchan)`` with N(0, 1) samples for ``(seed_i, counter, channel + c)``."""
    for i in range(out.shape[0]):
        for c in range(out.shape[1]):
            key = _splitmix(np.uint64(seeds[i]) * np.uint64(1000003) + np.uint64(counter))
            key = _splitmix(key ^ np.uint64(channel + c + 1) * np.uint64(0x632BE59BD9B4E019))
            k2 = _splitmix(key)
            u1 = ((key >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740993.0)
            u2 = (k2 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
            out[i, c] = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
