"""pneumanip's version, read once from its one source: the installed distribution or pyproject.toml."""

import functools


@functools.cache
def version() -> str:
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
