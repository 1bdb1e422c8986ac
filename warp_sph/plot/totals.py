"""Every run: the conserved totals of totals.csv over time (energies, momentum change, relative drift
of mass and total energy)."""

from __future__ import annotations

from .common import RunData, as_run_data, new_figure

TOTALS_SIZE = (7.0, 7.5)


def draw_totals(fig, run: RunData) -> dict | None:
    """The conserved totals of totals.csv over time; None (and nothing drawn) if there are none."""
    totals = run.totals()
    if totals is None or "time" not in totals:
        return None
    fig.clf()
    t = totals["time"]
    energies = [k for k in totals if k.endswith("energy")]
    momenta = [k for k in totals if k.startswith("momentum")]
    drifts = [k for k in ("mass", "total_energy") if k in totals]
    others = [k for k in totals if k not in {"time", "step", *energies, *momenta, *drifts}]
    panels = [p for p in (energies, momenta, drifts, others) if p]
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False).ravel()
    for ax, keys in zip(axes, panels):
        for key in keys:
            y = totals[key]
            if keys is drifts:
                ref = y[0]
                y = (y - ref) / abs(ref) if ref != 0 else y - ref
                label = f"({key} - initial) / |initial|" if ref != 0 else f"{key} - initial"
            elif keys is momenta:
                # Often zero in total: the change is what conservation is about.
                y = y - y[0]
                label = f"{key} - initial"
            else:
                label = key
            ax.plot(t, y, ".-", ms=4, label=label.replace("_", " "))
        ax.legend(fontsize="small", loc="best")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("energy")
    if momenta:
        axes[panels.index(momenta)].set_ylabel("momentum change")
    if drifts:
        axes[panels.index(drifts)].set_ylabel("relative change")
    axes[-1].set_xlabel("time")
    fig.suptitle(f"{run.name}: conserved totals")
    return {"columns": [k for k in totals if k not in ("time", "step")], "rows": len(t)}


def totals_figure(run):
    """A matplotlib Figure of totals.csv (None if the run has no totals)."""
    run = as_run_data(run)
    fig = new_figure(TOTALS_SIZE)
    info = draw_totals(fig, run)
    return None if info is None else fig
