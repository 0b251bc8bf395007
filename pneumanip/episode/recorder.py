"""What :func:`pneumanip.episode.run` asks of a recorder: the interface :class:`Recorder`.

:class:`pneumanip.recording.RerunRecorder` is the one pneumanip ships; any object with these three methods
records a run (a test's probe, a logger to another format). ``run`` checks it before the run starts.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class Recorder(Protocol):
    """A run's recorder: started once, given every control period, closed once.

    ``run`` calls :meth:`start` after the reset, :meth:`log` after each control period of the recorded
    simulation, and :meth:`close` at the end, also when the run fails or is interrupted. An ``OSError``
    from ``log`` or ``close`` (a full disk) ends the recording, not the run; the run's result says why.
    """

    def start(self, *, scene, sim, config, controller: str, seed: int, axes, target, controllers) -> None:
        """Begin the recording.

        Args:
          scene: the :class:`~pneumanip.scenes.base.Scene`.
          sim: the :class:`~pneumanip.sim.simulation.Simulation`, reset to the start.
          config: the run's parameter tree.
          controller: the controller's name.
          seed: the run's seed.
          axes: the scene's :class:`~pneumanip.scenes.base.Axis` tuple.
          target: ``(nsim, naxis)`` targets, SI, in axis order.
          controllers: the scene's controllers by name.
        """

    def log(self, *, sim, t: float, position, controllers) -> None:
        """Take the state after a control period.

        Args:
          sim: the simulation, just stepped.
          t: the simulation time, s.
          position: ``(nsim, naxis)`` axis positions, SI, in axis order.
          controllers: the scene's controllers by name.
        """

    def close(self) -> None:
        """Finish the recording; safe to call twice. Raises ``OSError`` when its output could not be written."""


@runtime_checkable
class LogsFromC(Recorder, Protocol):
    """A :class:`Recorder` that can also take its samples from C, so the run's control periods need not return
    to Python for it (:class:`~pneumanip.sim.periods.Periods`): ``run`` asks once, after the first period."""

    def native_log(self, sim, rows: int):
        """``(extra, xlog)``: the cells to read after each period, ``(address, stride)`` each (simulation 0's
        address and the bytes to the next simulation's), and the ``(rows, nsim, len(extra))`` float64 array
        they are logged into, row by row as the run's samples (any strides with a row's cells adjacent; a batch
        writes fastest into a simulation's rows together, ``np.zeros((nsim, rows, n)).transpose(1, 0, 2)``);
        ``log`` is then not called."""


METHODS = ("start", "log", "close")
"""The methods of :class:`Recorder`, each of which a recorder must have, callable."""


def is_recorder(obj) -> bool:
    """Whether ``obj`` has every method of :class:`Recorder` (``isinstance`` would accept attributes that are not
    callable)."""
    return all(callable(getattr(obj, m, None)) for m in METHODS)
