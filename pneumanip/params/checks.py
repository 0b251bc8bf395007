"""Checks used by the parameter dataclasses' ``__post_init__``.

Each raises :class:`~pneumanip.errors.ConfigError` naming the field, the value
received and what is allowed, so a bad value stops construction, never a run.
"""

import math

from pneumanip.errors import ConfigError


def finite(owner: str, name: str, value) -> float:
    """Return ``value`` as float, or raise if it is not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{owner}.{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ConfigError(f"{owner}.{name} must be finite, got {v}")
    return v


def in_range(owner: str, name: str, value, lo=None, hi=None, *, lo_open=False, hi_open=False):
    """Raise unless ``lo <= value <= hi`` (open ends where asked)."""
    v = finite(owner, name, value)
    bad = (
        (lo is not None and (v <= lo if lo_open else v < lo))
        or (hi is not None and (v >= hi if hi_open else v > hi))
    )
    if bad:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise ConfigError(f"{owner}.{name} must be in {left}{lo_s}, {hi_s}{right}, got {v:g}")
    return v


def positive(owner: str, name: str, value) -> float:
    """Raise unless ``value > 0``."""
    return in_range(owner, name, value, 0.0, None, lo_open=True)


def nonnegative(owner: str, name: str, value) -> float:
    """Raise unless ``value >= 0``."""
    return in_range(owner, name, value, 0.0, None)


def one_of(owner: str, name: str, value, allowed):
    """Raise unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        opts = ", ".join(repr(a) for a in allowed)
        raise ConfigError(f"{owner}.{name} must be one of {opts}, got {value!r}")
    return value


def did_you_mean(name: str, options) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``options`` to ``name``, or ``""``."""
    import difflib

    close = difflib.get_close_matches(name, [str(o) for o in options], n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


# --- the public Python API's arguments: the type, then the range, each error naming the argument -------


def _got(value) -> str:
    from pneumanip.errors import short_repr

    return f"{type(value).__name__} {short_repr(value, 40)}"


def arg_type(func: str, name: str, value, types, what: str, *, none: bool = False):
    """``value`` if it is one of ``types`` (or None with ``none``), else ArgumentTypeError.

    A bool is not taken for a number (``True`` is an int to Python, not to a user).
    """
    from pneumanip.errors import ArgumentTypeError

    types = types if isinstance(types, tuple) else (types,)
    if value is None and none:
        return value
    if isinstance(value, types) and not (isinstance(value, bool) and bool not in types):
        return value
    raise ArgumentTypeError(f"{func}(): {name} must be {what}{' or None' if none else ''}, got {_got(value)}")


def arg_int(func: str, name: str, value, lo: int | None = None, hi: int | None = None, *, none: bool = False):
    """``value`` as an int in ``[lo, hi]`` (numpy integers too), else ArgumentTypeError or ConfigError."""
    import numpy as np

    arg_type(func, name, value, (int, np.integer), "an integer", none=none)
    if value is None:
        return None
    value = int(value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        span = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(f"{func}(): {name} must be an integer {span}, got {value}")
    return value


def arg_number(func: str, name: str, value, *, positive: bool = False, none: bool = False):
    """``value`` as a finite float (> 0 with ``positive``), else ArgumentTypeError or ConfigError."""
    import numpy as np

    arg_type(func, name, value, (int, float, np.integer, np.floating), "a number", none=none)
    if value is None:
        return None
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ConfigError(f"{func}(): {name} must be a {'positive ' if positive else ''}finite number, got {v!r}")
    return v


def arg_mapping(func: str, name: str, value, *, none: bool = True) -> dict | None:
    """``value`` if it is a mapping with text keys (or None), else ArgumentTypeError."""
    from collections.abc import Mapping

    arg_type(func, name, value, Mapping, "a dict", none=none)
    if value is not None:
        for k in value:
            arg_type(func, f"a key of {name}", k, str, "text")
    return value


def arg_callable(func: str, name: str, value, *, none: bool = True):
    from pneumanip.errors import ArgumentTypeError

    if value is None and none or callable(value):
        return value
    raise ArgumentTypeError(f"{func}(): {name} must be callable{' or None' if none else ''}, got {_got(value)}")
