"""The HTML report of a run: one self-contained page (plotly.js inline, no network) with the
summary, interactive plots and a 3D animation of the robot along its trajectory.

User text (job names, titles, messages) is HTML-escaped; figure data is embedded as JSON with
'<' escaped, so nothing from an input file can become markup or script. The plots' numbers go in
as plotly.js typed arrays (plot_values), the tables' as decimal text.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np

from .figures import thinned
from .files import replace_from_temporary
from .tables import cell

MAX_POINTS = 3000  # per trace; longer series are thinned (the files hold every sample)

# The plots' arrays go into the page as plotly.js typed arrays ({"dtype", "bdata": base64}, read
# since plotly.js 2.28), in float32 where that moves no value by more than this fraction of the
# values' span: a tenth of a pixel on a plot 1000 pixels high, whose axis spans at least that.
# Float32 keeps 7 significant digits, so this holds unless a line is nearly flat far from zero;
# such a line stays float64. The plots take a third of the room of decimal text in the page and
# json.dumps is about ten times faster; what the user reads as numbers (the tables) stays decimal.
SPAN_FRACTION = 1e-4
_TYPED_ARRAY = {np.dtype(np.float32): "f4", np.dtype(np.float64): "f8", np.dtype(np.int32): "i4"}


def html_table(header: list[str], rows: list[list]) -> str:
    """An HTML table of escaped cells; floats shown with 5 significant digits, None as a dash."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(cell(v))}</td>" for v in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _stride(n: int) -> int:
    return max(1, int(np.ceil(n / MAX_POINTS)))


def plot_values(values) -> np.ndarray:
    """Values for a plot: float32 where every value stays within SPAN_FRACTION of their span
    (the plot looks the same), else float64 as they are.

    Parameters
    ----------
    values : array_like of float
        What a plot draws, e.g. a line's y [any unit].

    Returns
    -------
    numpy.ndarray
        The values as float32 or float64, same shape.
    """
    exact = np.asarray(values, dtype=np.float64)
    single = exact.astype(np.float32)
    span = np.ptp(exact) if exact.size else 0.0
    return single if np.all(np.abs(single - exact) <= SPAN_FRACTION * span) else exact


def _typed_array(value) -> dict:
    """json.dumps' hook for the figures: a numpy array as a plotly.js typed array (little-endian,
    as the browsers' are); NaN and infinities refused, as JSON refuses them."""
    if not isinstance(value, np.ndarray) or value.dtype not in _TYPED_ARRAY:
        raise TypeError(f"{type(value).__name__} {getattr(value, 'dtype', '')} cannot go into a plot")
    if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
        raise ValueError("a plot's values hold NaN or infinity")
    data = np.ascontiguousarray(value, dtype=value.dtype.newbyteorder("<"))
    spec = {"dtype": _TYPED_ARRAY[value.dtype], "bdata": base64.b64encode(data).decode("ascii")}
    if value.ndim > 1:
        spec["shape"] = ",".join(map(str, value.shape))
    return spec


def time_figure(t, series: list[tuple[str, np.ndarray, str]], ylabel: str, title: str) -> dict:
    """A plotly figure (as a dict) of named series over t [s]; dash 'dash' for the second style.
    Series longer than MAX_POINTS are thinned to their smallest and largest values per bucket
    (servoarm.io.figures.thinned), so their peaks stay in the plot."""
    traces = []
    for name, y, dash in series:
        x, y = thinned(t, y, MAX_POINTS)
        traces.append(
            {
                "type": "scatter",
                "mode": "lines",
                "name": name,
                "x": plot_values(x),
                "y": plot_values(y),
                "line": {"dash": dash, "width": 1.5},
            }
        )
    return {
        "data": traces,
        "layout": {
            "title": {"text": title},
            "xaxis": {"title": {"text": "t [s]"}},
            "yaxis": {"title": {"text": ylabel}},
            "height": 380,
            "margin": {"l": 70, "r": 20, "t": 50, "b": 50},
        },
    }


def _box_mesh(points: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (..., 8 m, 3) and triangles (12 m, 3) of square boxes of half-width `width` [m]
    along the m segments between consecutive `points` (..., m + 1, 3): the links as simple
    solids, for any number of poses at once (the leading dimensions)."""
    box = np.array(
        [
            [0, 1, 2],
            [1, 3, 2],
            [4, 6, 5],
            [5, 6, 7],
            [0, 4, 1],
            [1, 4, 5],
            [2, 3, 6],
            [3, 7, 6],
            [0, 2, 4],
            [2, 6, 4],
            [1, 5, 3],
            [3, 5, 7],
        ],
        dtype=np.int32,
    )
    p0, p1 = points[..., :-1, :], points[..., 1:, :]
    d = p1 - p0
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    axis = np.where(length > 1e-9, d / np.maximum(length, 1e-300), [0.0, 0.0, 1.0])
    helper = np.eye(3)[np.argmin(np.abs(axis), axis=-1)]
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(axis, u)
    # Corner order per box: (end p0, p1) x (su -1, 1) x (sv -1, 1), as the triangles number them.
    corners = [end + width * (su * u + sv * v) for end in (p0, p1) for su in (-1, 1) for sv in (-1, 1)]
    vertices = np.stack(corners, axis=-2).reshape(*points.shape[:-2], -1, 3)
    triangles = (box[None] + 8 * np.arange(d.shape[-2], dtype=np.int32)[:, None, None]).reshape(-1, 3)
    return vertices, triangles


def robot_animation(result, frames: int) -> dict:
    """A plotly 3D figure with frames: the robot's links as boxes between its joint frames, the
    target and actual TCP paths, and the TCP moving along them."""
    robot, sim, tr = result.job.robot, result.sim, result.tracks
    picks = np.unique(np.linspace(0, len(sim.t) - 1, frames).round().astype(int))
    origins = np.stack([robot.frames(sim.q[i])[:, :3, 3] for i in picks])  # (frames, 8, 3)
    reach = float(np.linalg.norm(origins - origins[:, :1], axis=2).max())
    width = 0.025 * reach
    vertices, triangles = _box_mesh(origins, width)
    x, y, z = (plot_values(vertices[..., n]) for n in range(3))  # (frames, 8 m) each, one scene
    k = _stride(len(sim.t))
    target, actual = tr.target[::k, :3, 3], tr.actual[::k, :3, 3]

    def mesh(f):
        return {"type": "mesh3d", "x": x[f], "y": y[f], "z": z[f]}

    def tcp(i):
        p = tr.actual[i, :3, 3]
        return {"type": "scatter3d", "x": [p[0]], "y": [p[1]], "z": [p[2]]}

    data = [
        dict(
            mesh(0),
            i=triangles[:, 0],
            j=triangles[:, 1],
            k=triangles[:, 2],
            color="#f0a030",
            opacity=1.0,
            flatshading=True,
            name="robot",
        ),
        {
            "type": "scatter3d",
            "mode": "lines",
            "name": "target TCP",
            "x": plot_values(target[:, 0]),
            "y": plot_values(target[:, 1]),
            "z": plot_values(target[:, 2]),
            "line": {"width": 4, "color": "#1f77b4"},
        },
        {
            "type": "scatter3d",
            "mode": "lines",
            "name": "actual TCP",
            "x": plot_values(actual[:, 0]),
            "y": plot_values(actual[:, 1]),
            "z": plot_values(actual[:, 2]),
            "line": {"width": 3, "color": "#d62728", "dash": "dash"},
        },
        dict(tcp(picks[0]), mode="markers", name="TCP", marker={"size": 5, "color": "#000"}),
    ]
    all_points = np.concatenate([origins.reshape(-1, 3), target, actual])
    low, high = all_points.min(axis=0) - width, all_points.max(axis=0) + width
    names = [str(n) for n in range(len(picks))]  # by index: times may round alike
    frame_list = [
        {"name": n, "data": [mesh(f), tcp(i)], "traces": [0, 3]} for f, (n, i) in enumerate(zip(names, picks))
    ]
    step = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}}
    layout = {
        "title": {"text": "robot along the trajectory (links as boxes between the DH frames)"},
        "height": 650,
        "scene": {
            "aspectmode": "data",
            "camera": {"eye": {"x": 1.6, "y": -1.6, "z": 1.0}},
            **{
                f"{a}axis": {"range": [float(low[n]), float(high[n])], "title": {"text": f"{a} [m]"}}
                for n, a in enumerate("xyz")
            },
        },
        "updatemenus": [
            {
                "type": "buttons",
                "showactive": False,
                "direction": "left",
                "x": 0.0,
                "y": 0.0,
                "xanchor": "right",
                "yanchor": "top",
                "pad": {"t": 60, "r": 10},
                "buttons": [
                    {
                        "label": "play",
                        "method": "animate",
                        "args": [
                            None,
                            {
                                "frame": {"duration": 40, "redraw": True},
                                "fromcurrent": True,
                                "transition": {"duration": 0},
                            },
                        ],
                    },
                    {"label": "pause", "method": "animate", "args": [[None], step]},
                ],
            }
        ],
        "sliders": [
            {
                "currentvalue": {"prefix": "t = ", "suffix": " s"},
                "pad": {"t": 30},
                "x": 0.1,
                "len": 0.9,
                "steps": [
                    {"label": f"{sim.t[i]:.3f}", "method": "animate", "args": [[n], step]} for n, i in zip(names, picks)
                ],
            }
        ],
    }
    return {"data": data, "layout": layout, "frames": frame_list}


def run_figures(result) -> dict[str, dict]:
    """The report's figures by element id."""
    tr, sim = result.tracks, result.sim
    figs = {}
    for i, name in enumerate("xyz"):
        figs[f"tcp-{name}"] = time_figure(
            tr.t,
            [("target", tr.target[:, i, 3] * 1e3, "solid"), ("actual", tr.actual[:, i, 3] * 1e3, "dash")],
            f"{name} [mm]",
            f"TCP {name}: target against actual",
        )
    figs["deviation"] = time_figure(
        tr.t,
        [(f"{n} actual - target", tr.deviation[:, i] * 1e3, "solid") for i, n in enumerate("xyz")],
        "deviation [mm]",
        "TCP deviation at equal times",
    )
    figs["orientation"] = time_figure(
        tr.t,
        [("orientation", np.degrees(tr.orientation_deviation), "solid")],
        "angle [deg]",
        "TCP orientation deviation",
    )
    for key, values, label in (
        ("following-error", np.degrees(sim.following_error), "following error [deg]"),
        ("speed", np.degrees(sim.v), "joint speed [deg/s]"),
        ("torque", sim.motor_torque, "motor torque [Nm]"),
        ("current", sim.current, "current [A]"),
    ):
        figs[key] = time_figure(sim.t, [(f"axis {j + 1}", values[:, j], "solid") for j in range(6)], label, label)
    figs["robot3d"] = robot_animation(result, result.job.spec.output.animation_frames)
    return figs


def summary_section(summary) -> str:
    """The run's key values as tables, its warnings and events as lists (all escaped).

    Parameters
    ----------
    summary : servoarm.twin.results.RunSummary
        The run's summary.

    Returns
    -------
    str
        HTML.
    """
    tcp = summary.tcp
    parts = [
        html_table(
            ["TCP deviation at equal times", "x", "y", "z"],
            [["maximum [mm]", *tcp.max_deviation_mm], ["RMS [mm]", *tcp.rms_deviation_mm]],
        ),
        html_table(
            ["orientation", "maximum [deg]", "RMS [deg]"],
            [["angle target to actual", tcp.max_orientation_deviation_deg, tcp.rms_orientation_deviation_deg]],
        ),
    ]
    rows = [
        [
            m.move,
            m.start_s,
            m.end_s,
            m.start.delay_s,
            m.start.peak_deviation_mm,
            m.start.settling_time_s,
            m.end.overshoot_mm,
            m.end.settling_time_s,
        ]
        for m in summary.moves
    ]
    parts.append(
        html_table(
            [
                "move",
                "start [s]",
                "end [s]",
                "start: delay [s]",
                "peak deviation [mm]",
                "speeds settled [s]",
                "end: overshoot [mm]",
                "settled [s]",
            ],
            rows,
        )
    )
    p = summary.peaks
    rows = [
        [
            j + 1,
            p.joint_speed_rad_s.target[j],
            p.joint_speed_rad_s.actual[j],
            p.joint_acceleration_rad_s2.actual[j],
            p.joint_jerk_rad_s3.actual[j],
            p.motor_torque_Nm[j],
            p.current_A[j],
        ]
        for j in range(6)
    ]
    parts.append(
        html_table(
            [
                "axis",
                "peak speed target [rad/s]",
                "actual [rad/s]",
                "peak acceleration [rad/s^2]",
                "peak jerk [rad/s^3]",
                "peak motor torque [Nm]",
                "peak current [A]",
            ],
            rows,
        )
    )
    for heading, items in (
        ("Limits reached", summary.warnings),
        ("Planner events", summary.plan_events),
        ("Error", [summary.error] if summary.error else []),
    ):
        if items:
            parts.append(
                f"<h3>{html.escape(heading)}</h3><ul>"
                + "".join(f"<li>{html.escape(str(x))}</li>" for x in items)
                + "</ul>"
            )
    if not summary.warnings:
        parts.append("<p>No limit was reached.</p>")
    return "\n".join(parts)


PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;margin:1.5em;max-width:1200px}} table{{border-collapse:collapse;margin:0.6em 0}}
td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}} th{{background:#eee}} .plot{{margin:1em 0}}</style>
<script>{plotly}</script></head>
<body><h1>{title}</h1>
{body}
<script>
const figures = {figures};
for (const [id, fig] of Object.entries(figures)) {{
  Plotly.newPlot(id, fig.data, fig.layout, {{responsive: true}}).then(gd => {{
    if (fig.frames) Plotly.addFrames(gd, fig.frames);
  }});
}}
</script></body></html>
"""


def write_report(path, title: str, sections: list[tuple[str, str]], figures: dict[str, dict]) -> None:
    """Write a self-contained page: `sections` (heading, HTML already escaped) and then the
    `figures` (plotly figure dicts by element id; their numpy arrays, float32, float64 or int32,
    go in as typed arrays, see plot_values)."""
    from plotly.offline import get_plotlyjs

    body = [f"<h2>{html.escape(heading)}</h2>\n{content}" for heading, content in sections]
    body.append("<h2>Plots</h2>" + "".join(f'<div class="plot" id="{html.escape(i)}"></div>' for i in figures))
    data = json.dumps(figures, separators=(",", ":"), allow_nan=False, default=_typed_array).replace("<", "\\u003c")
    fields = {"title": html.escape(title), "body": "\n".join(body), "figures": data}
    head, tail = PAGE.split("{plotly}")
    parts = (head.format(**fields), get_plotlyjs(), tail.format(**fields))

    def write(tmp):  # in parts: joining them first copies the 5 MB of plotly.js once more
        with open(tmp, "w", encoding="utf-8") as file:
            file.writelines(parts)

    replace_from_temporary(Path(path), write)


def write_run_report(result, path, title: str, extra_sections=()) -> None:
    write_report(
        path, title, [*extra_sections, ("Summary of the run", summary_section(result.summary))], run_figures(result)
    )
