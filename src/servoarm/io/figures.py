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


def tcp_figure(result, title: str):
    """Target and actual TCP x, y, z [mm] over time, and their deviation [mm]."""
    tr = result.tracks
    fig, ax = _figure(4, 9)
    for i, name in enumerate("xyz"):
        ax[i].plot(*thinned(tr.t, tr.target[:, i, 3] * 1e3), label="target", lw=1.5)
        ax[i].plot(*thinned(tr.t, tr.actual[:, i, 3] * 1e3), "--", label="actual", lw=1.2)
        ax[i].set_ylabel(f"{name} [mm]")
        ax[i].grid(alpha=0.3)
    ax[0].legend(**BESIDE)
    for i, name in enumerate("xyz"):
        ax[3].plot(*thinned(tr.t, tr.deviation[:, i] * 1e3), label=f"{name} actual\n- target")
    ax[3].set_ylabel("deviation [mm]")
    ax[3].set_xlabel("t [s]")
    ax[3].legend(**BESIDE)
    ax[3].grid(alpha=0.3)
    ax[0].set_title(f"{title}: TCP, target against actual")
    fig.align_ylabels(ax)
    return fig


def joints_figure(result, title: str):
    """Per axis: following error [deg], joint speed [deg/s], motor torque [Nm], current [A]."""
    sim = result.sim
    fig, ax = _figure(4, 10)
    panels = (
        (np.degrees(sim.following_error), "following error [deg]"),
        (np.degrees(sim.v), "joint speed [deg/s]"),
        (sim.motor_torque, "motor torque [Nm]"),
        (sim.current, "current [A]"),
    )
    for a, (values, label) in zip(ax, panels):
        for j in range(6):
            a.plot(*thinned(sim.t, values[:, j]), lw=1, label=f"axis {j + 1}")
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


def save_run_figures(result, out: Path, title: str) -> list[str]:
    """Write tcp.png and joints.png of a run into the folder `out`; returns their names."""
    names = []
    for name, make in (("tcp.png", tcp_figure), ("joints.png", joints_figure)):
        save_figure(make(result, title), Path(out) / name)
        names.append(name)
    return names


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
