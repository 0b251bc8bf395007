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
