"""The sweep's summary: summary.csv of every recorded run, one PNG per varied numeric field, and
the text table that `servoarm sweep` prints."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import numpy as np

from ..io.tables import text_table
from .sweep_build import Sweep
from .sweep_store import RunStore


def write_summary(sweep: Sweep, out) -> tuple[Any, list[str]]:
    """Write summary.csv (every recorded run of the sweep, in its order) and the plots.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    out : str or pathlib.Path
        Its output folder (with runs/).

    Returns
    -------
    (pyarrow.Table, list of str)
        The recorded runs, and the names of the files written.
    """
    from ..io.files import write_table

    out = Path(out)
    table = RunStore(out, sweep).read()
    columns = {
        name: np.asarray(table.column(name).to_pylist(), dtype=object)
        for name in table.column_names
        if name != "parameters"
    }
    write_table(columns, csv_path=out / "summary.csv")
    return table, ["summary.csv"] + plot_sweep(sweep, table, out)


def _numeric(values: list) -> Optional[np.ndarray]:
    """The values as floats (NaN for None), or None if one is no number."""
    if any(v is not None and (isinstance(v, (bool, str)) or not isinstance(v, (int, float))) for v in values):
        return None
    return np.array([np.nan if v is None else v for v in values], float)


def plot_columns(sweep: Sweep, table) -> list[str]:
    """The numeric parameter columns that vary (at most 12)."""
    found = []
    for c, kind in sweep.columns.items():
        if kind in ("int", "float") and len(set(table.column(c).to_pylist())) > 1:
            found.append(c)
    return found[:12]


def plot_sweep(sweep: Sweep, table, out: Path) -> list[str]:
    """One PNG per varied numeric field: each plot value against it, one line per value of
    another varied field with at most 6 values (if there is one). Failed runs are left out."""
    ok = table.filter(np.array([s != "failed" for s in table.column("status").to_pylist()], bool))
    if ok.num_rows == 0:
        return []
    xs = plot_columns(sweep, ok)
    written = []
    for x in xs:
        others = [c for c in sweep.columns if c != x and 1 < len(set(ok.column(c).to_pylist())) <= 6]
        name = f"sweep-{x}.png".replace("/", "_")
        _plot_against(ok, x, others[0] if others else None, sweep, Path(out) / name)
        written.append(name)
    return written


def _plot_against(table, x: str, group: Optional[str], sweep: Sweep, path: Path) -> None:
    from ..io.figures import new_figure
    from ..io.files import save_figure

    xv = _numeric(table.column(x).to_pylist())
    groups = table.column(group).to_pylist() if group else [None] * len(xv)
    fig, axes = new_figure(
        len(sweep.plot_values), 1, figsize=(8, 3.2 * len(sweep.plot_values)), sharex=True, squeeze=False
    )
    for ax, y in zip(axes[:, 0], sweep.plot_values):
        yv = _numeric(table.column(y).to_pylist())
        for g in dict.fromkeys(groups):
            k = np.array([gg == g for gg in groups])
            ax.plot(xv[k], yv[k], "o", ms=3, alpha=0.5, color=f"C{len(ax.lines) // 2 % 10}")
            at, median = _medians(xv[k], yv[k])
            ax.plot(at, median, "-", color=ax.lines[-1].get_color(), label=f"{group} = {g}" if group else "median")
        ax.set_ylabel(_label(y))
        ax.grid(alpha=0.3)
        if group and ax is axes[0, 0]:
            ax.legend(loc="best", fontsize=8, title="lines: medians", framealpha=0.6)
    axes[-1, 0].set_xlabel(x)
    axes[0, 0].set_title(f"sweep {sweep.name}: {table.num_rows} runs against {x}")
    save_figure(fig, path)


def _medians(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct x (finite, sorted) and the median of the finite y at each."""
    keep = np.isfinite(x) & np.isfinite(y)
    at = np.unique(x[keep])
    return at, np.array([np.median(y[keep][x[keep] == v]) for v in at])


def _label(name: str) -> str:
    """'max_distance_mm' as 'max distance [mm]'."""
    for unit in ("mm", "deg", "Nm", "s"):
        if name.endswith(f"_{unit}"):
            return f"{name.removesuffix(f'_{unit}').replace('_', ' ')} [{unit}]"
    return name.replace("_", " ")


def summary_text(sweep: Sweep, table, limit: int = 10) -> str:
    """The runs as a text table: all if few, else the `limit` with the smallest and the largest
    maximum TCP distance; then the failed runs with their errors."""
    rows = table.to_pylist()
    ok = sorted((r for r in rows if r["status"] != "failed"), key=lambda r: r["max_distance_mm"])
    shown = ok if len(ok) <= 2 * limit else ok[:limit] + [None] + ok[-limit:]
    params = [c for c in sweep.columns if len({r[c] for r in rows}) > 1][:6]  # those that vary here
    head = ["run_id", *params, "status", "max_distance_mm", "max_orientation_deviation_deg", "limits_reached"]
    lines = text_table(head, [[r[h] for h in head] if r else None for r in shown])
    failed = [r for r in rows if r["status"] == "failed"]
    lines += [f"failed {r['run_id']}: {r['parameters']}: {(r['error'] or '-').splitlines()[0]}" for r in failed[:limit]]
    if len(failed) > limit:
        lines.append(f"... and {len(failed) - limit} more failed runs (summary.csv has them all)")
    return "\n".join(lines)
