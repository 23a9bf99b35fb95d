"""PNG figures of a run (matplotlib), for papers: the TCP (target against actual, as the paper's
Figure 6) and the axes (following errors, speeds, motor torques, currents).

Long lines are drawn thinned (:func:`thinned`: the smallest and largest value of each of a few
thousand buckets, so peaks and the envelope of oscillations stay as they are), and legends sit
at a fixed place beside the axes: finding the "best" place scans every point of every line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .files import save_figure

MAX_POINTS = 4000  # per drawn line: about three per pixel column of a 9-inch figure at 100 dpi
BESIDE = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}  # right of the axes


def thinned(t, y, points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most `points` samples of the line y(t) that draw like all of it: t and y (n,) split
    into (points - 2) / 2 buckets of consecutive samples, of each bucket its smallest and largest
    y in their order in time, and the first and last sample. Shorter lines come back as they are.

    Parameters
    ----------
    t, y : (n,) arrays
        The abscissa (e.g. times [s], increasing) and the values.
    points : int
        Most samples to keep, at least 4.

    Returns
    -------
    t, y : arrays of at most `points` samples, a subset of the given ones.
    """
    t, y = np.asarray(t), np.asarray(y)
    n = len(y)
    if n <= points:
        return t, y
    buckets = (points - 2) // 2
    size = -(-n // buckets)  # samples per bucket, the last one padded with the last sample
    padded = np.concatenate([y, np.full(size * buckets - n, y[-1])]).reshape(-1, size)
    start = np.arange(len(padded)) * size
    low, high = start + padded.argmin(axis=1), start + padded.argmax(axis=1)
    keep = np.unique(np.concatenate([[0, n - 1], np.minimum(low, n - 1), np.minimum(high, n - 1)]))
    return t[keep], y[keep]


def new_figure(rows: int = 1, cols: int = 1, figsize=(8.0, 4.5), layout: str | None = "constrained", **subplots):
    """A plain matplotlib Figure with a grid of axes: not pyplot's, so no global backend is
    chosen for the caller and it is freed like any object; it draws to PNG as it is.

    Parameters
    ----------
    rows, cols : int
        The grid of axes.
    figsize : (float, float)
        Width and height [inch].
    layout : {"constrained", None}
        matplotlib's layout engine, or fixed margins.
    **subplots
        Passed to `matplotlib.figure.Figure.subplots` (sharex, squeeze, ...).

    Returns
    -------
    (matplotlib.figure.Figure, axes)
        The figure and its axes as `Figure.subplots` gives them.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    return fig, fig.subplots(rows, cols, **subplots)


def _figure(rows: int, height: float, width: float = 9.0):
    """A figure of `rows` panels over one time axis, `width` x `height` inches, with fixed margins
    (room for the tick labels on the left and the legends on the right): a layout engine would
    measure every text of the figure once more before drawing it. A plain Figure, not pyplot's:
    it draws to PNG without a backend chosen and is freed like any object."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    ax = fig.subplots(rows, 1, sharex=True)
    fig.subplots_adjust(
        left=1.125 / width, right=1 - 1.3 / width, top=1 - 0.4 / height, bottom=0.55 / height, hspace=0.1
    )
    return fig, ax


# The panels of joints.png: (name of its lines, the log channel (n, 6) in the units drawn, label).
JOINT_PANELS = (
    ("following error", lambda sim: np.degrees(sim.following_error), "following error [deg]"),
    ("joint speed", lambda sim: np.degrees(sim.v), "joint speed [deg/s]"),
    ("motor torque", lambda sim: sim.motor_torque, "motor torque [Nm]"),
    ("current", lambda sim: sim.current, "current [A]"),
)


def run_lines(result) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The lines that a run's figures draw, thinned, by name: ``"target x"``, ``"actual x"``,
    ``"deviation x"`` [mm] (and y, z) over the TCP's times, and ``"<panel> <axis>"`` (e.g.
    ``"current 3"``) of JOINT_PANELS over the log's times. All that tcp_figure and
    joints_figure need, and small enough to hand to another process.

    Parameters
    ----------
    result : servoarm.twin.job.RunResult
        The run.

    Returns
    -------
    dict of str to (t, y)
        Each line's times [s] and values, at most MAX_POINTS each.
    """
    tr, sim = result.tracks, result.sim
    lines = {}
    for i, name in enumerate("xyz"):
        lines[f"target {name}"] = thinned(tr.t, tr.target[:, i, 3] * 1e3)
        lines[f"actual {name}"] = thinned(tr.t, tr.actual[:, i, 3] * 1e3)
        lines[f"deviation {name}"] = thinned(tr.t, tr.deviation[:, i] * 1e3)
    for panel, channel, _ in JOINT_PANELS:
        values = channel(sim)
        for j in range(6):
            lines[f"{panel} {j + 1}"] = thinned(sim.t, values[:, j])
    return lines


def tcp_figure(lines, title: str):
    """Target and actual TCP x, y, z [mm] over time, and their deviation [mm], from run_lines."""
    fig, ax = _figure(4, 9)
    for i, name in enumerate("xyz"):
        ax[i].plot(*lines[f"target {name}"], label="target", lw=1.5)
        ax[i].plot(*lines[f"actual {name}"], "--", label="actual", lw=1.2)
        ax[i].set_ylabel(f"{name} [mm]")
        ax[i].grid(alpha=0.3)
    ax[0].legend(**BESIDE)
    for name in "xyz":
        ax[3].plot(*lines[f"deviation {name}"], label=f"{name} actual\n- target")
    ax[3].set_ylabel("deviation [mm]")
    ax[3].set_xlabel("t [s]")
    ax[3].legend(**BESIDE)
    ax[3].grid(alpha=0.3)
    ax[0].set_title(f"{title}: TCP, target against actual")
    fig.align_ylabels(ax)
    return fig


def joints_figure(lines, title: str):
    """Per axis: following error [deg], joint speed [deg/s], motor torque [Nm], current [A], from
    run_lines."""
    fig, ax = _figure(len(JOINT_PANELS), 10)
    for a, (panel, _, label) in zip(ax, JOINT_PANELS):
        for j in range(6):
            a.plot(*lines[f"{panel} {j + 1}"], lw=1, label=f"axis {j + 1}")
        a.set_ylabel(label)
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=8, **BESIDE)
    ax[-1].set_xlabel("t [s]")
    ax[0].set_title(f"{title}: axes")
    fig.align_ylabels(ax)
    return fig


def joint_kinematics_figure(plan, joint_names, limits, title: str = ""):
    """Joint angles, speeds, accelerations and jerks of a plan over time [deg, deg/s, ...], with
    the limits dashed where an axis comes near them.

    Parameters
    ----------
    plan : servoarm.motion.plan.Plan
        Its t [s] and q, qd, qdd, qddd (N, 6) [rad, rad/s, rad/s^2, rad/s^3] are drawn.
    joint_names : sequence of 6 str
    limits : (speed, acceleration, jerk)
        The joint limits (6,) each [rad/s, rad/s^2, rad/s^3].
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    deg = 180 / np.pi
    rows = (
        ("angle [deg]", plan.q, None),
        ("speed [deg/s]", plan.qd, limits[0]),
        ("acceleration [deg/s^2]", plan.qdd, limits[1]),
        ("jerk [deg/s^3]", plan.qddd, limits[2]),
    )
    fig, axes = _figure(len(rows), 11, width=11)
    for ax, (label, values, limit) in zip(axes, rows):
        for j in range(6):
            (line,) = ax.plot(*thinned(plan.t, values[:, j] * deg), lw=1, label=joint_names[j])
            if limit is not None and np.abs(values[:, j]).max() > 0.5 * limit[j]:
                ax.axhline(limit[j] * deg, ls="--", lw=0.7, color=line.get_color())
                ax.axhline(-limit[j] * deg, ls="--", lw=0.7, color=line.get_color())
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, **BESIDE)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title + "  (dashed: joint limits near which an axis comes)")
    fig.align_ylabels(axes)
    return fig


RUN_FIGURES = (("tcp.png", tcp_figure), ("joints.png", joints_figure))


def save_run_figures(lines, out: Path, title: str) -> list[str]:
    """Write tcp.png and joints.png of a run's lines (run_lines) into the folder `out`, each
    atomically; returns their names."""
    for name, make in RUN_FIGURES:
        save_figure(make(lines, title), Path(out) / name)
    return [name for name, _ in RUN_FIGURES]


def frequency_map_figure(first, second, frequency, names: tuple[str, str], title: str):
    """The lowest natural frequency [Hz] over a grid of two joint angles [rad] (shown in degrees)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5.5), layout="constrained")
    ax = fig.subplots()
    mesh = ax.pcolormesh(np.degrees(second), np.degrees(first), frequency, shading="auto", cmap="viridis")
    lines = ax.contour(np.degrees(second), np.degrees(first), frequency, colors="white", linewidths=0.6)
    ax.clabel(lines, fontsize=7, fmt="%.3g")
    fig.colorbar(mesh, ax=ax, label="lowest natural frequency [Hz]")
    ax.set_xlabel(f"{names[1]} [deg]")
    ax.set_ylabel(f"{names[0]} [deg]")
    ax.set_title(title)
    return fig
