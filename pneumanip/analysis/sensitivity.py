"""How far each uncertain assumption of the drive model moves a scene's metrics.

Every assumption the drive's defaults rest on has a documented plausible range (the sources are
in the dataclasses' docstrings and pneumanip/actuators/README.md). :func:`sensitivity` runs the
scene with each assumption at the two ends of its range, everything else at its default, and
reports the main axis' metrics beside the nominal run's: the table tells a user what to
measure on their rig first (the assumptions that move the result most).
"""

import dataclasses

from pneumanip.episode.loop import run
from pneumanip.scenes.base import Scene


@dataclasses.dataclass(frozen=True)
class Assumption:
    """One uncertain assumption: its paths below the drive, the two ends of its range, why.

    Attributes:
      label: what it is, for the table.
      paths: field paths below ``drives.<drive>.``, set together (both lines, say).
      low, high: the ends of its plausible range, in the field's unit (or a text value).
      why: where the range comes from.
    """

    label: str
    paths: tuple[str, ...]
    low: object
    high: object
    why: str


ASSUMPTIONS = (
    Assumption("heat transfer coefficient, W/(m^2 K)", ("thermo.heat_transfer_w_m2_k",), 5.0, 100.0,
               "free to forced convection of gases (Incropera and DeWitt, Table 1.1); default 25"),
    Assumption("chambers adiabatic / isothermal (the limits)", ("thermo.model",), "adiabatic", "isothermal",
               "the two limits of heat exchange; default: heat exchange"),
    Assumption("line length, m (both lines)", ("tube_a.length_m", "tube_b.length_m"), 0.5, 2.0,
               "where the valve is mounted; default 1 m (assumed)"),
    Assumption("valve leakage, l/min", ("valve.leakage_lpm",), 0.0, 20.0,
               "0 to the MPYE's stated maximum (the default)"),
    Assumption("valve capacity, l/min", ("valve.nominal_flow_lpm",), 315.0, 385.0,
               "the MPYE's 350 l/min +-10 % tolerance"),
    Assumption("rating reference state", ("valve.rating_reference",), "ANR", "DIN 1343",
               "how the data sheet's litres are read; default DIN 1343 (the MPYE catalogue)"),
    Assumption("spool time constant, s", ("valve.spool_time_constant_s",), 1.0e-3, 5.0e-3,
               "around the 95 Hz limit frequency's 1.7 ms (the default)"),
    Assumption("dry friction level (breakaway and Coulomb)", ("friction.scale",), 0.7, 1.3,
               "the seed's 3.5 kgf breakaway +-30 % (its 'stochastic character')"),
    Assumption("Stribeck velocity, m/s", ("friction.stribeck_velocity_m_s",), 0.003, 0.03,
               "the order measured on lip seals, mm/s to cm/s; default 0.01 (assumed)"),
    Assumption("viscous friction, N s/m", ("friction.viscous_n_s_m",), 20.0, 120.0,
               "a third to twice the assumed 60 N s/m"),
    Assumption("dead volume per end, m^3", ("cylinder.dead_volume_a_m3", "cylinder.dead_volume_b_m3"), 2e-6, 2e-5,
               "end caps and ports, 2-20 cm^3; default 5 cm^3 (assumed)"),
)


def _metrics(result, axis: str) -> dict:
    m = result.metrics[axis][0]
    return {"steady_state_error": m.steady_state_error, "settling_time_s": m.settling_time_s,
            "overshoot": m.overshoot, "air_consumption_nl": float(result.air_nl[0]), "failed": result.error}


def sensitivity(scene: Scene, *, controller: str | None = None, duration_s: float | None = None, seed: int = 0,
                overrides: dict | None = None, starts: dict | None = None, targets: dict | None = None,
                assumptions=ASSUMPTIONS) -> dict:
    """The main axis' metrics at each end of every assumption's range, and nominal.

    Returns:
      ``{"scene", "controller", "axis", "nominal": metrics, "assumptions": [{"label", "paths",
      "low", "high", "why", "at_low": metrics, "at_high": metrics}]}``; an assumption whose path
      the scene's drive does not have (a Coulomb value above a lowered breakaway, say) reports the
      error in ``"skipped"``.
    """
    axis = scene.axis(scene.main_axis)
    base = dict(overrides or {})
    controller = scene.check_controller(controller)

    def once(extra: dict) -> dict:
        r = run(scene, controller=controller, duration_s=duration_s, seed=seed, overrides={**base, **extra},
                starts=starts, targets=targets)
        return _metrics(r, axis.name)

    out = {"scene": scene.name, "controller": controller, "axis": axis.name, "unit": axis.unit,
           "nominal": once({}), "assumptions": []}
    for a in assumptions:
        row = {"label": a.label, "paths": [f"drives.{axis.drive}.{p}" for p in a.paths], "low": a.low,
               "high": a.high, "why": a.why}
        try:
            for end, value in (("at_low", a.low), ("at_high", a.high)):
                row[end] = once({p: value for p in row["paths"]})
        except Exception as exc:  # noqa: BLE001  (a ConfigError: this drive cannot take that end)
            row["skipped"] = str(exc).splitlines()[0]
        out["assumptions"].append(row)
    return out


__all__ = ["ASSUMPTIONS", "Assumption", "sensitivity"]
