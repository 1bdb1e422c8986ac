"""Report of a validation run: markdown tables, JSON, PNG plots (plots need matplotlib; skipped
with a printed note when it is missing)."""

from __future__ import annotations

import datetime
import json
import math
import platform
from pathlib import Path

import numpy as np

from .metrics import L1_DEFINITION
from .problems import FIGURES

__all__ = ["format_table", "json_ready", "markdown_report", "write_plots", "write_report"]


def _cell(value, fmt: str) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "**NO**"
    if isinstance(value, (int, float, np.integer, np.floating)):
        if isinstance(value, (float, np.floating)) and not math.isfinite(value):
            return "nan" if math.isnan(value) else str(value)
        return format(value, fmt) if fmt else str(value)
    return str(value)


def format_table(result: dict) -> str:
    """A markdown table of result["runs"] with the columns result["columns"]."""
    columns = result["columns"]
    lines = ["| " + " | ".join(header for _, header, _ in columns) + " |",
             "| " + " | ".join("---:" if fmt else "---" for _, _, fmt in columns) + " |"]
    for run in result["runs"]:
        lines.append("| " + " | ".join(_cell(run.get(key), fmt) for key, _, fmt in columns) + " |")
    failures = [f"resolution {run['resolution']}: {run['failure']}" for run in result["runs"] if run.get("failure")]
    if failures:
        lines.append("")
        lines.extend(f"- run failed: {f}" for f in failures)
    return "\n".join(lines)


def _title(result: dict) -> str:
    t = result.get("t_end")
    if not t:
        return result["problem"]
    return f"{result['problem']} (t_end = {t:g}; resolution = {result['resolution_meaning']})"


def markdown_report(results: list[dict], meta: dict) -> str:
    lines = ["# warp_sph validation report", ""]
    lines += [f"- {key}: {value}" for key, value in meta.items() if key != "l1_definition"]
    lines += ["", "**L1 definition.** " + L1_DEFINITION, "",
              "`build s` is construction (scene set-up; kernel compilation on a cold cache), `wall s` the time "
              "stepping to t_end (synchronised, analysis excluded). Orders are between a row and the row above.", ""]
    for result in results:
        lines += [f"## {_title(result)}", ""]
        if result.get("error"):
            lines += [f"**Problem failed to run:** `{result['error']}`", ""]
            continue
        lines += [f"config: `{result['config']}`", ""]
        for key, text in result.get("definitions", {}).items():
            lines.append(f"- {key}: {text}")
        lines += ["", format_table(result), ""]
        for name in result.get("plots", []):
            lines += [f"![{result['problem']}]({name})", ""]
    return "\n".join(lines)


def json_ready(value):
    """numpy -> python, NaN/Inf -> None, drops the 'plot' entries (numpy arrays for the figures)."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items() if k != "plot"}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except Exception as exc:  # missing or broken matplotlib: the report is written without figures
        return None, exc
    return plt, None


def write_plots(results: list[dict], out_dir: Path, log=print) -> bool:
    """One PNG per problem into out_dir, drawn by its problem module (problems.FIGURES, by result["kind"]);
    sets result["plots"]. False (with a note) without matplotlib."""
    plt, error = _pyplot()
    if plt is None:
        log(f"note: matplotlib is not available ({error}); skipping plots, tables and JSON are still written")
        return False
    for result in results:
        plot = result.get("plot") or {}
        if not plot:
            continue
        name = f"{result['problem']}.png"
        figure = FIGURES.get(result["kind"])
        if figure is None:
            continue
        fig = figure(plt, result)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        result["plots"] = [name]
    return True


def write_report(results: list[dict], out_dir, meta: dict, plots: bool = True, log=print) -> Path:
    """Write report.md, results.json and the PNGs to out_dir; returns the markdown path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if plots:
        write_plots(results, out_dir, log=log)
    path = out_dir / "report.md"
    path.write_text(markdown_report(results, meta) + "\n")
    (out_dir / "results.json").write_text(json.dumps({"meta": json_ready(meta), "problems": json_ready(results)},
                                                     indent=1) + "\n")
    return path


def default_meta(device, quick: bool, problems, extra: dict | None = None) -> dict:
    import warp as wp

    from .. import __version__

    dev = wp.get_device(device) if device not in (None, "auto") else wp.get_device()
    meta = {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "device": f"{dev} ({dev.name})",
        "warp": wp.__version__,
        "warp_sph": __version__,
        "python": platform.python_version(),
        "host": platform.node(),
        "mode": "quick" if quick else "default",
        "problems": ", ".join(problems),
        "l1_definition": L1_DEFINITION,
    }
    meta.update(extra or {})
    return meta
