"""The package's exceptions: one small base class, subclasses of built-ins."""


class PneumanipError(Exception):
    """Base class of every error pneumanip raises on purpose."""


class ConfigError(PneumanipError, ValueError):
    """A parameter, model or command is invalid; raised before a run starts."""


class ArgumentTypeError(ConfigError, TypeError):
    """An argument of the Python API has the wrong type; the message names the function and argument.

    Both a :class:`ConfigError` (so the command line reports it in one line) and a ``TypeError``.
    """


class SimulationDiverged(PneumanipError, RuntimeError):
    """A run left the physically possible range; says where and when.

    Attributes:
      time: simulation time (s) at which the check failed.
      sim: index of the simulation in its batch.
      what: the drive or object and the quantity that failed.
    """

    def __init__(self, message: str, *, time: float, sim: int = 0, what: str = ""):
        super().__init__(message)
        self.time = time
        self.sim = sim
        self.what = what


class FitFailed(PneumanipError, RuntimeError):
    """An identification could not be made: the starting model cannot replay the record, or the search failed."""


class OutputError(PneumanipError, OSError):
    """An output (a recording, a trace, a results file) could not be written: disk full, a size limit,
    a device that refuses writes. The message names the output and the reason."""


def quote(text: str, n: int = 40) -> str:
    """``repr`` of ``text``, a field of a user's file quoted in a message; one longer than ``n`` characters is
    described by its length (``<81 characters>``), none of it shown: a line of a file that is not CSV (a
    password file's) is one whole field."""
    return repr(text) if len(text) <= n else f"<{len(text)} characters>"


def short_repr(value, limit: int = 80) -> str:
    """``repr(value)``, cut to ``limit`` characters and a few levels (a value nested thousands deep too)."""
    import reprlib

    r = reprlib.Repr()
    r.maxlevel, r.maxstring, r.maxother, r.maxlist, r.maxdict = 3, limit, limit, 6, 6
    text = r.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
