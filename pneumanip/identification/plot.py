"""Pictures of a fit: the data against the fitted and the initial model (PNG, rerun recording)."""

import numpy as np

from pneumanip.identification.fit import Fit
from pneumanip.identification.record import Data


def plot_fit(fit: Fit, data: Data, path: str) -> None:
    """A PNG: position (mm) and, where recorded, both chamber pressures (bar), measured, fitted and initial."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = fit.simulated
    rows = 3 if data.p is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(10, 2.6 * rows + 0.6), sharex=True, squeeze=False)
    ax = axes[0, 0]
    ax.plot(data.t, data.x * 1e3, color="black", lw=1.2, label="measured")
    ax.plot(data.t, s["x_fit"] * 1e3, color="tab:blue", lw=1.0, label=f"fitted (RMS {fit.rms_position_m * 1e3:.3f} mm)")
    ax.plot(data.t, s["x_initial"] * 1e3, color="tab:orange", lw=0.8, ls="--",
            label=f"initial model (RMS {fit.rms_position_initial_m * 1e3:.2f} mm)")
    ax.set_ylabel(f"{fit.axis} (mm)")
    ax.legend(loc="best", fontsize=8)
    if data.p is not None:
        for c, name in enumerate(("p_A", "p_B")):
            ax = axes[1 + c, 0]
            ax.plot(data.t, data.p[:, c] / 1e5, color="black", lw=1.0, label="measured")
            ax.plot(data.t, s["p_fit"][:, c] / 1e5, color="tab:blue", lw=0.9, label="fitted")
            ax.plot(data.t, s["p_initial"][:, c] / 1e5, color="tab:orange", lw=0.8, ls="--", label="initial model")
            ax.set_ylabel(f"{name} (bar abs)")
            ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"{fit.scene}: identification of {fit.axis} from {data.path}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def record_fit(fit: Fit, data: Data, path: str) -> None:
    """A rerun recording with the measured and simulated series side by side, on a ``t`` timeline."""
    import rerun as rr

    rec = rr.RecordingStream("pneumanip-identify")
    rec.save(path)
    times = rr.TimeColumn("t", duration=np.asarray(data.t))
    s = fit.simulated
    series = {f"{fit.axis}/measured_m": data.x, f"{fit.axis}/fitted_m": s["x_fit"],
              f"{fit.axis}/initial_m": s["x_initial"]}
    if data.p is not None:
        for c, name in enumerate(("p_a", "p_b")):
            series[f"{name}/measured_pa"] = data.p[:, c]
            series[f"{name}/fitted_pa"] = s["p_fit"][:, c]
            series[f"{name}/initial_pa"] = s["p_initial"][:, c]
    for entity, values in series.items():
        rec.send_columns(entity, indexes=[times], columns=rr.Scalars.columns(scalars=np.asarray(values, float)))
    rec.flush()
    rec.disconnect()
