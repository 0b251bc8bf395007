"""The pneumatic layer stepped with MuJoCo: one or many simulations (:mod:`~pneumanip.sim.simulation`), their
control periods in compiled code (:mod:`~pneumanip.sim.periods`) and a drive's finite-difference linearisation
(:mod:`~pneumanip.sim.linearisation`).
"""

from pneumanip._face import lazy

_FACE = {
    "Simulation": "simulation",
    "Linearisation": "linearisation",
    "linearise_drive": "linearisation",
}

__getattr__ = lazy(__name__, _FACE)


__all__ = ["Linearisation", "Simulation", "linearise_drive"]
