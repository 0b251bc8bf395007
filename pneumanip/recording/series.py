"""What a recording logs, column by column: the SI data of a sample row, the series the panels show,
and the buffer that holds the rows until they are sent.

:func:`data_series` lists the row's columns in order (the order
:meth:`~pneumanip.recording.recorder.RerunRecorder._sample_scalars` fills them); :func:`shown_series`
derives the ``display/`` entities from those columns, in engineering units.
"""

from __future__ import annotations

import json

import numpy as np
import rerun as rr

from pneumanip.params.config import get_path, leaf_paths
from pneumanip.recording._names import (
    display_unit,
    entity_path,
    label,
    shown_error,
    shown_position,
    shown_pressure,
    signal_label,
)

_C_POSITION, _C_TARGET, _C_ERROR, _C_VELOCITY = (31, 119, 180), (190, 190, 190), (214, 39, 40), (44, 160, 44)
_C_BAND = (44, 160, 44)
_C_CURRENT = (227, 119, 194)
# one colour per chamber and drive: drive k takes the k-th pair, A then B (matplotlib's tab10 with its
# grey, which reads as the plot's grid, swapped for a light orange)
_TAB10 = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
          (227, 119, 194), (188, 189, 34), (23, 190, 207), (255, 187, 120)]
_WIDE, _THIN = 2.0, 1.0
_BENEATH = _THIN + 2.0
"""Width of a position drawn beneath its thin target: where the axis holds at its target, a pixel of
the position shows either side of the target's line."""


def chamber_colours(k: int) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
    """The colours of drive ``k``'s chambers A and B (distinct for five drives, then repeating)."""
    return _TAB10[(2 * k) % 10], _TAB10[(2 * k + 1) % 10]


def parameters_property(config) -> rr.AnyValues:
    """Every config leaf as two aligned lists, ``path`` and ``value`` (JSON text).

    Two columns, not one per leaf: each property field is a column of the file's chunk index, which
    the writer holds a row of for every chunk until the footer
    (see :data:`~pneumanip.recording.recorder.SEND_PERIOD_S`).
    """
    paths = list(leaf_paths(config))
    return rr.AnyValues(path=paths, value=[_json_value(get_path(config, p)) for p in paths])


def _json_value(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return json.dumps(bool(value))
    if isinstance(value, (int, np.integer)):
        return json.dumps(int(value))
    if isinstance(value, (float, np.floating)):
        return json.dumps(float(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (tuple, list)) and all(
        isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in value
    ):
        return json.dumps([float(v) if isinstance(v, (float, np.floating)) else int(v) for v in value])
    return json.dumps(repr(value))



def data_series(axes, drives, proportional, onoff, signals) -> list[tuple[str, str, tuple | None]]:
    """``[(path, label, colour)]`` of the SI data, one per column of a sample row, in the row's order.

    Args:
      axes: the scene's axes.
      drives: every drive's name, in the layer's order.
      proportional, onoff: the names of the drives with a proportional, and with an on/off, valve.
      signals: ``[(key, where, [(signal, series names)])]`` of the controllers.
    """
    series = [(entity_path("axes", a.name, "position"), label(a.name, "position", a.unit), _C_POSITION)
              for a in axes]
    series += [(entity_path("axes", a.name, "target"), label(a.name, "target", a.unit), _C_TARGET) for a in axes]
    series += [(entity_path("axes", a.name, "error"), label(a.name, "error = target - position", a.unit),
                _C_ERROR) for a in axes]
    series += [(entity_path("axes", a.name, "velocity"), label(a.name, "velocity", f"{a.unit}/s"), _C_VELOCITY)
               for a in axes]
    colours = [chamber_colours(j) for j in range(len(drives))]
    series += [(entity_path("drives", d, "pressure_a"), label(d, "p_A", "Pa abs"), colours[j][0])
               for j, d in enumerate(drives)]
    series += [(entity_path("drives", d, "pressure_b"), label(d, "p_B", "Pa abs"), colours[j][1])
               for j, d in enumerate(drives)]
    series += [(entity_path("drives", d, "current_ma"), label(d, "valve current", "mA"), _C_CURRENT)
               for d in proportional]
    series += [(entity_path("drives", d, "dac_code"), label(d, "DAC code"), None) for d in proportional]
    series += [(entity_path("drives", d, "command"), label(d, "valve command"), _C_CURRENT) for d in onoff]
    series += [(entity_path("controllers", where, n), signal_label(where, n), None)
               for _, where, sigs in signals for _, names in sigs for n in names]
    series.append((entity_path("air", "consumption_nl"), label("air", "drawn", "NL, DIN 1343"), None))
    return series


def shown_series(axes, drives) -> list[tuple]:
    """The ``display/`` entities: ``(path, names, colours, widths, columns, factor, constants)`` each.

    An entity's series are the row's ``columns`` (of :func:`data_series`) times ``factor``, then the
    ``constants`` (the settling band); one instance each, drawn in that order. A target is drawn thin on
    top of its wider position, so both show where they coincide.
    """
    na, nd = len(axes), len(drives)
    shown = []
    for k, a in enumerate(axes):
        unit, f = display_unit(a.unit)
        shown.append((shown_position(a.name), [label(a.name, "position", unit), label(a.name, "target", unit)],
                      [_C_POSITION, _C_TARGET], [_BENEATH, _THIN], [k, na + k], f, []))
        shown.append((shown_error(a.name), [label(a.name, "error", unit)] + [label(a.name, "band", unit)] * 2,
                      [_C_ERROR, _C_BAND, _C_BAND], [_WIDE, _THIN, _THIN], [2 * na + k], f,
                      [a.band * f, -a.band * f]))
    for j, d in enumerate(drives):
        shown.append((shown_pressure(d), [label(d, "p_A", "bar abs"), label(d, "p_B", "bar abs")],
                      list(chamber_colours(j)), [_WIDE, _WIDE], [4 * na + j, 4 * na + nd + j], 1e-5, []))
    return [(p, n, c, w, np.array(cols, dtype=np.int64), f, np.array(consts, float))
            for p, n, c, w, cols, f, consts in shown]


class Samples:
    """Rows of samples held until sent: one array, allocated once and refilled every period."""

    def __init__(self, shape: tuple[int, ...], capacity: int):
        self.t = np.empty(capacity)
        self.rows = np.empty((capacity, *shape))
        self.n = 0

    @property
    def full(self) -> bool:
        return self.n == len(self.t)

    def next(self, t: float) -> np.ndarray:
        """The row to fill for time ``t``."""
        self.t[self.n] = t
        self.n += 1
        return self.rows[self.n - 1]

    def take(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, rows)`` held so far (copies), and empty."""
        n, self.n = self.n, 0
        return self.t[:n].copy(), self.rows[:n].copy()


__all__ = ["Samples", "chamber_colours", "data_series", "parameters_property", "shown_series"]
