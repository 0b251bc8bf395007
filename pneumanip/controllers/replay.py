"""Command replay: every axis' valve command as a file says, from the time it says.

The commands file is CSV: a header ``t_s,<axis>,...`` and one row per change, the valve
command of each named axis from that time on (a DAC code for a proportional valve, -1/0/1
for an on/off valve); lines starting with ``#`` are comments. Axes not named hold their rest
command (a proportional valve's null code, a 5/3 valve's centre, a 5/2 valve where it starts).
A run's ``--trace`` file is read the same way (its ``<axis>_cmd`` columns), so a recorded move,
the simulator's or a rig's, replays as it was commanded. A file ``pneumanip excite`` writes says in its
``#`` lines where the axis starts, for how long and, where the rest command holds a load, with which
chamber pressures (:func:`read_header`); ``pneumanip run`` starts there unless told otherwise.
"""

import dataclasses
import math
import re

import numpy as np

from pneumanip._csv import number_rows, rows
from pneumanip._native.jit import njit
from pneumanip.actuators.valves import PROPORTIONAL
from pneumanip.controllers.base import AxisIO, Controller, ControllerSpec, EachSim, bind, bind_each
from pneumanip.errors import ConfigError, quote
from pneumanip.params import checks as v


@dataclasses.dataclass(frozen=True)
class ReplayParams:
    """Attributes:
      commands: path of the commands file (``--commands``).
      until_s: rows after the first one past this time are not read (``pneumanip run`` sets the run's
        duration); 0 reads the whole file.
    """

    commands: str = ""
    until_s: float = 0.0

    def __post_init__(self):
        if not isinstance(self.commands, str):
            raise v.ConfigError(f"ReplayParams.commands must be a file path, got {self.commands!r}")
        v.nonnegative("ReplayParams", "until_s", self.until_s)


TRACE_ONLY = ("_p_a_pa", "_p_b_pa", "_current_ma", "_flow_a_in_lpm", "_flow_a_out_lpm", "_supply_gauge_pa")
"""Suffixes of a trace's columns that are measurements, not commands."""


def read_commands(path: str, axes: dict[str, AxisIO] | dict[str, object],
                  until_s: float = 0.0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(t, {axis: commands})`` from a commands or trace file; ``axes`` names the axes that may appear.

    A column ``<axis>`` or ``<axis>_cmd`` is that axis' command (a trace's ``<axis>`` is its position
    and is not read when ``<axis>_cmd`` is there). The file is read as a stream into an array of
    floats, refused past :data:`~pneumanip._csv.MAX_FILE_BYTES`, and (``until_s`` > 0) no further than
    the first row after ``until_s``: a run of that duration never reads the rest.

    Raises:
      ConfigError: naming the file, line and column: no ``t_s``, an unknown axis or one given twice, a value
      that is not an ASCII number, time not increasing, no command row.
    """
    flag = "--commands"
    stream = rows(path, flag)
    first = next(stream, None)
    if first is None:
        raise ConfigError(f"{flag} {path}: empty; expected a header t_s,<axis>,...")
    head = [h.strip() for h in first[1]]
    if head[0] != "t_s":
        raise ConfigError(f"{flag} {path}: the first column must be t_s, got {quote(head[0])}")
    seen = set()
    for h in head:
        if h in seen:
            raise ConfigError(f"{flag} {path}: column {quote(h)} is given twice; give each column once")
        seen.add(h)
    cols = {}
    for k, h in enumerate(head[1:], start=1):
        name = h.removesuffix("_cmd")
        if h.endswith(TRACE_ONLY):
            continue  # a trace's pressures and currents: data, not commands
        if h.endswith("_cmd") or f"{h}_cmd" not in head:
            if name not in axes:
                raise ConfigError(f"{flag} {path}: column {quote(h)} names no axis (axes: {', '.join(axes)})")
            if name in cols:
                raise ConfigError(f"{flag} {path}: axis {name!r} has two columns ({name!r} and {name + '_cmd'!r}); "
                                  "give it one")
            cols[name] = k
    if not cols:
        raise ConfigError(f"{flag} {path}: no axis column (axes: {', '.join(axes)})")
    values = number_rows(stream, head, f"{flag} {path}",
                         lambda n, i, r: f"{flag} {path}: line {i} has {len(r)} values, the header {len(head)}",
                         until=lambda v: 0 < until_s < v[-len(head)])  # a row after the run's end: the rest unread
    if not values:
        raise ConfigError(f"{flag} {path}: no commands, only a header; add rows t_s,<command>,...")
    data = np.frombuffer(values, dtype=float).reshape(-1, len(head))
    t = data[:, 0]
    if not np.all(np.isfinite(data)):
        raise ConfigError(f"{flag} {path}: every value must be finite")
    if t.size and (np.any(np.diff(t) <= 0) or t[0] < 0):
        raise ConfigError(f"{flag} {path}: t_s must start at >= 0 and increase from row to row")
    return t, {name: data[:, k].copy() for name, k in cols.items()}


@dataclasses.dataclass(frozen=True)
class Header:
    """What a commands file's ``#`` lines say of the run it was made for: the axis' start, the run's duration (s),
    and the chamber gauge pressures (A, B) the rest command holds the load with; empty where the file says none."""

    starts: dict = dataclasses.field(default_factory=dict)
    duration_s: float | None = None
    initial_gauge_pa: dict = dataclasses.field(default_factory=dict)


HEADER_LINES, HEADER_LINE_CHARS = 64, 1024
"""How far :func:`read_header` reads: the ``#`` lines of a file ``excite`` writes are a few, and short."""
_START = re.compile(r"# start (\w+)=(\S+), duration (\S+) s$")
_REST = re.compile(r"# rest command -?\d+ .*chamber gauge pressures (\S+), (\S+) Pa$")


def read_header(path: str) -> Header:
    """The run a commands file was made for, from its ``#`` lines before the header row (as
    :meth:`~pneumanip.identification.excitation.Excitation.write` writes them).

    Raises:
      ConfigError: a ``# start`` or ``# rest command`` line whose numbers do not read, naming the file and line
      (a file that cannot be opened says nothing: :func:`read_commands` names why).
    """
    starts, duration, pressures = {}, None, {}
    axis = None
    try:
        f = open(path, errors="replace")
    except OSError:
        return Header()  # no file to read: read_commands says so
    with f:
        for n in range(1, HEADER_LINES + 1):
            line = f.readline(HEADER_LINE_CHARS)  # bounded: a file with no line ends is read_commands' to refuse
            if not line.startswith("#"):
                break
            line = line.rstrip("\r\n")
            try:
                if m := _START.match(line):
                    axis, duration = m[1], float(m[3])
                    starts[axis] = float(m[2])
                elif (m := _REST.match(line)) and axis is not None:
                    pressures[axis] = (float(m[1]), float(m[2]))
            except ValueError:
                raise ConfigError(f"--commands {path}: line {n} ({quote(line[:60])}): its numbers do not read") \
                    from None
            if duration is not None and not (math.isfinite(duration) and duration > 0):
                raise ConfigError(f"--commands {path}: line {n}: duration {duration:g} s; allowed: a positive time")
    return Header(starts, duration, pressures)


def check_commands(path: str, axis: str, c: np.ndarray, valve) -> None:
    """Raise unless every command ``c`` of ``axis`` is one ``valve`` takes, naming the first that is not."""
    if valve.kind == PROPORTIONAL:
        bad = (c < 0) | (c > valve.levels) | (c != np.round(c))
        allowed = f"DAC codes 0..{valve.levels}"
    else:
        bad = ~np.isin(c, (-1.0, 0.0, 1.0) if valve.positions == 3 else (-1.0, 1.0))
        allowed = "-1, 0, 1" if valve.positions == 3 else "-1, 1 (a 5/2 valve)"
    if bad.any():
        raise ConfigError(f"--commands {path}: axis {axis!r} command {c[bad][0]:g} "
                          f"(row {int(np.argmax(bad)) + 1}) is not one of {allowed}")


class Replay(Controller):
    """Writes the file's commands for every named axis, the rest command for the others."""

    def __init__(self, params: ReplayParams, ios: list[AxisIO]):
        if not params.commands:
            raise ConfigError("controller 'replay' needs a commands file: --commands FILE.csv")
        self.ios = ios
        self.axes = tuple(io.axis for io in ios)
        self.t, cmds = read_commands(params.commands, {io.axis: io for io in ios}, params.until_s)
        self.cmd = {}
        for io in ios:
            if io.axis in cmds:
                check_commands(params.commands, io.axis, cmds[io.axis], io.drives[0].valve)
                self.cmd[io.axis] = cmds[io.axis]

    def reset(self, start, target):
        self.rest = {io.axis: io.sim.layer.cmd[:, io.j].copy() for io in self.ios}
        nrow = self.t.size
        self._table = np.stack([self.cmd.get(io.axis, np.zeros(nrow)) for io in self.ios], axis=1)
        self._has = np.array([io.axis in self.cmd for io in self.ios], np.int64)
        self._cols = np.array([io.j for io in self.ios], np.int64)
        self._rest = np.ascontiguousarray(np.stack([self.rest[io.axis] for io in self.ios], axis=1))
        self._t_cell = np.zeros(1)

    def update(self, t):
        self._t_cell[0] = t
        _update(self._t_cell, *self._args())

    def _args(self) -> tuple:
        return self.t, self._table, self._has, self._cols, self._rest, self.ios[0].sim.layer.cmd

    def native_calls(self) -> list | None:
        return bind(_update, self.ios[0].sim.times(), *self._args())

    def native_calls_of(self, sim: int) -> list | None:
        i = slice(sim, sim + 1)
        t, table, has, cols, rest, cmd = self._args()
        return bind(_update, self.ios[0].sim.times()[i], t, table, has, cols, rest[i], cmd[i])

    def native_calls_each(self, nsim: int) -> list | None:
        t, table, has, cols, rest, cmd = self._args()
        return bind_each(_update, nsim, EachSim(self.ios[0].sim.times()), t, table, has, cols, EachSim(rest),
                         EachSim(cmd))

    def signals(self):
        return {}

    def report(self, sim=0):
        return {"commands": len(self.t), "until_s": float(self.t[-1]) if self.t.size else math.nan}


@njit(cache=True, any_layout=True)  # called from Python and from the compiled control periods: compiled ahead
def _update(time, t_rows, table, has, cols, rest, cmd):
    """Every axis' command at the earliest of ``time`` ``(nsim,)``: row ``k`` of ``table`` ``(nrow, naxis)``, the
    last of ``t_rows`` at or before it, where the axis ``has`` commands, else its ``rest`` ``(nsim, naxis)``;
    into ``cmd[:, cols[a]]``."""
    t = time[0]
    for i in range(1, time.shape[0]):
        t = min(t, time[i])
    k = np.searchsorted(t_rows, t + 1e-9, side="right") - 1
    for a in range(cols.shape[0]):
        for i in range(cmd.shape[0]):
            cmd[i, cols[a]] = table[k, a] if has[a] != 0 and k >= 0 else rest[i, a]


SPEC = ControllerSpec(
    "replay", "the valve commands of a file (--commands), open loop, on every axis it names",
    lambda ios, config, period_s: Replay(config["replay"], ios),
    params=ReplayParams, valve=None, unit=None, pressure=False, whole_scene=True)
