"""pneumanip: servo-pneumatic manipulators for construction automation, simulated on MuJoCo.

Subpackages, bottom up: :mod:`~pneumanip.params` (the parameter tree, units, checks),
:mod:`~pneumanip.actuators` (the pneumatic drives and the layer that couples them to MuJoCo),
:mod:`~pneumanip.sim` (the layer stepped with MuJoCo), :mod:`~pneumanip.controllers`,
:mod:`~pneumanip.scenes`, :mod:`~pneumanip.episode` (the loop that runs a scene),
:mod:`~pneumanip.recording` (rerun), :mod:`~pneumanip.sweep`, :mod:`~pneumanip.identification`,
:mod:`~pneumanip.analysis`, :mod:`~pneumanip.plots` and :mod:`~pneumanip.cli`; models in ``pneumanip/mjcf``.
:func:`linearise` gives any scene's axis as a ``control.StateSpace``.
"""

from pneumanip.errors import ConfigError, PneumanipError, SimulationDiverged


def __getattr__(name: str):
    # looked up when first asked for: importlib.metadata alone costs a command that never prints the version
    # (pneumanip --help, pneumanip scenes) tens of milliseconds, and MuJoCo and python-control come with
    # linearise, not with the package
    if name == "__version__":
        from pneumanip._version import version as _version

        globals()["__version__"] = value = _version()
        return value
    if name == "linearise":  # pneumanip.analysis.statespace.linearise
        from pneumanip.analysis.statespace import linearise as value

        globals()["linearise"] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ConfigError", "PneumanipError", "SimulationDiverged", "__version__", "linearise"]
