"""pneumanip: servo-pneumatic manipulators for construction automation, simulated on MuJoCo.

Subpackages: :mod:`pneumanip.actuators` (the pneumatic drives and the layer that couples them
to MuJoCo), :mod:`pneumanip.controllers`, :mod:`pneumanip.scenes`; models in ``pneumanip/mjcf``.
:func:`linearise` gives any scene's axis as a ``control.StateSpace``.
"""

from pneumanip.errors import ConfigError, PneumanipError, SimulationDiverged

__version__ = "0.1.0"


def linearise(scene, axis: str, *, at=None, set=None):
    """``axis`` of ``scene`` linearised at ``at`` (MuJoCo + layer, finite differences): a ``control.StateSpace``.

    ``pneumanip.linearise("gantry", "x", at="x=600mm", set={"payload_kg": "60kg"})``; the arguments,
    states and signals are :func:`pneumanip.statespace.linearise`'s. MuJoCo and python-control are
    imported when it is called, not with the package.
    """
    from pneumanip.statespace import linearise as _linearise

    return _linearise(scene, axis, at=at, set=set)


__all__ = ["ConfigError", "PneumanipError", "SimulationDiverged", "__version__", "linearise"]
