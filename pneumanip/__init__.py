"""pneumanip: servo-pneumatic manipulators for construction automation, simulated on MuJoCo.

Subpackages: :mod:`pneumanip.actuators` (the pneumatic drives and the layer that couples them
to MuJoCo), :mod:`pneumanip.controllers`, :mod:`pneumanip.scenes`; models in ``pneumanip/mjcf``.
:func:`linearise` gives any scene's axis as a ``control.StateSpace``.
"""

from pneumanip.errors import ConfigError, PneumanipError, SimulationDiverged


def _version() -> str:
    """The installed distribution's version (pyproject.toml's, as built); a source tree that is not installed
    reads pyproject.toml itself, so the version has one source."""
    from importlib import metadata

    try:
        return metadata.version("pneumanip")
    except metadata.PackageNotFoundError:
        import tomllib
        from pathlib import Path

        try:
            with open(Path(__file__).parents[1] / "pyproject.toml", "rb") as f:
                return str(tomllib.load(f)["project"]["version"])
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "unknown"


def __getattr__(name: str) -> str:
    # __version__ is looked up when first asked for: importlib.metadata alone costs a command that never
    # prints the version (pneumanip --help, pneumanip scenes) tens of milliseconds
    if name == "__version__":
        globals()["__version__"] = version = _version()
        return version
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def linearise(scene, axis: str, *, at=None, set=None):
    """``axis`` of ``scene`` linearised at ``at`` (MuJoCo + layer, finite differences): a ``control.StateSpace``.

    ``pneumanip.linearise("gantry", "x", at="x=600mm", set={"payload_kg": "60kg"})``; the arguments,
    states and signals are :func:`pneumanip.statespace.linearise`'s. MuJoCo and python-control are
    imported when it is called, not with the package.
    """
    from pneumanip.statespace import linearise as _linearise

    return _linearise(scene, axis, at=at, set=set)


__all__ = ["ConfigError", "PneumanipError", "SimulationDiverged", "__version__", "linearise"]
