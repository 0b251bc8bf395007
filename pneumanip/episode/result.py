"""What a run produced: :class:`RunResult`, which :func:`pneumanip.episode.run` returns."""

import dataclasses

import numpy as np


@dataclasses.dataclass
class RunResult:
    """What a run produced.

    Attributes:
      t: ``(nsample,)`` sample times, s (the control instants); None for a run with ``trajectory=False``.
      position: ``(nsample, nsim, naxis)`` true axis positions (m or rad); None likewise.
      target: ``(nsim, naxis)`` targets.
      metrics: ``metrics[axis][sim]`` the move's :class:`MoveMetrics`.
      air_nl: ``(nsim,)`` air drawn from the supply, normal litres (DIN 1343).
      error: the divergence message, or None; the arrays hold what ran before it.
    """

    scene: str
    controller: str
    seed: int
    duration_s: float
    steps: int
    wall_s: float
    t: np.ndarray | None
    position: np.ndarray | None
    target: np.ndarray
    axes: tuple
    metrics: dict
    air_nl: np.ndarray
    error: str | None = None
    failed_sim: int | None = None
    reports: dict = dataclasses.field(default_factory=dict)
    output_error: str | None = None
    """Why the recorder stopped writing (a full disk, say), or None: the run went on without it."""
    warnings: list = dataclasses.field(default_factory=list)
    """``warnings[sim]``: what the run could not do as asked (an axis that did not move or never settled,
    a physical quantity outside its plausible range), each a sentence starting with what it is about."""
    stopped_early: bool = False
    """The ``watch`` hook stopped the run before its duration (a live viewer's window was closed): the
    metrics are those of what ran, up to ``duration_s``."""

    @property
    def realtime_factor(self) -> float:
        return self.duration_s * self.target.shape[0] / self.wall_s if self.wall_s > 0 else float("inf")

    def summary(self, sim: int = 0) -> dict:
        """The run's metrics as the CLI's ``--json`` object (SI units)."""
        return {
            "scene": self.scene,
            "seed": self.seed,
            "controller": self.controller,
            "duration_s": self.duration_s,
            "steps": self.steps,
            "wall_s": self.wall_s,
            "realtime_factor": self.realtime_factor,
            "air_consumption_nl": float(self.air_nl[sim]),
            "axes": {a.name: self.metrics[a.name][sim].as_dict(a.unit) for a in self.axes},
            **{k: v[sim] for k, v in self.reports.items()},
            "warnings": list(self.warnings[sim]) if self.warnings else [],
            **({"error": self.error} if self.error else {}),
            **({"stopped_early": True} if self.stopped_early else {}),
        }


__all__ = ["RunResult"]
