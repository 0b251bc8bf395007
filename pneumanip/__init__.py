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


def __getattr__(name: str) -> str:
    # __version__ is looked up when first asked for: importlib.metadata alone costs a command that never
    # prints the version (pneumanip --help, pneumanip scenes) tens of milliseconds
    if name == "__version__":
        from pneumanip._version import version as _version

        globals()["__version__"] = version = _version()
        return version
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def linearise(scene, axis: str, *, at=None, set=None):
    """``axis`` of ``scene`` linearised at ``at`` (MuJoCo + layer, finite differences): a ``control.StateSpace``.

    ``pneumanip.linearise("gantry", "x", at="x=600mm", set={"payload_kg": "60kg"})``; the arguments,
    states and signals are :func:`pneumanip.analysis.statespace.linearise`'s. MuJoCo and python-control are
    imported when it is called, not with the package.
    """
    from pneumanip.analysis.statespace import linearise as _linearise

    return _linearise(scene, axis, at=at, set=set)


__all__ = ["ConfigError", "PneumanipError", "SimulationDiverged", "__version__", "linearise"]
