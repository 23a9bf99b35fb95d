"""Pages of the documentation site that are generated from the package itself.

- ``generated/api/<subpackage>.rst``: one API page per subpackage, an ``automodule`` per module,
  found by walking the installed package (a new module appears without editing the docs).
- ``generated/schemas.md``: every field of the robot, task, job and sweep files, from their
  pydantic models (type, default, allowed values), so that the schema pages cannot drift.
- ``generated/cli.md``: the help of every command, from the command line's own parser.
"""

from __future__ import annotations

import importlib
import pkgutil
import typing
from pathlib import Path


# The order of the block diagram: each subpackage imports only from those before it.
SUBPACKAGES = {
    "io": "Files, errors, figures and reports",
    "kinematics": "Poses and angle sets",
    "model": "Robot files, the robot, its dynamics, URDF",
    "motion": "Moves, profiles, the planner, task files",
    "drives": "Controller tuning, the closed-loop simulation, single-axis analysis",
    "twin": "Jobs, the analysis of a run, its result folder, comparison with measurements, the paper",
    "studies": "Parameter studies (sweeps)",
}

# (title, module, class name, file format) of each file kind with a schema.
SCHEMAS = [
    ("Robot files", "servoarm.model.robotfile", "RobotSpec", "servoarm-robot/1"),
    ("Task files", "servoarm.motion.task", "TaskSpec", "servoarm-task/1"),
    ("Job files", "servoarm.twin.job", "JobSpec", "servoarm-job/1"),
    ("Sweep files", "servoarm.studies.sweep_spec", "SweepSpec", "servoarm-sweep/1"),
    ("Column maps", "servoarm.io.columnmap", "ColumnMapSpec", "servoarm-columns/1"),
]


def write_if_changed(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` unless it holds it already (keeps Sphinx's rebuilds incremental)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def modules_of(subpackage: str) -> list[str]:
    """The public modules of ``servoarm.<subpackage>``, in name order."""
    package = importlib.import_module(f"servoarm.{subpackage}")
    return sorted(
        f"servoarm.{subpackage}.{m.name}" for m in pkgutil.iter_modules(package.__path__) if not m.name.startswith("_")
    )


def api_page(subpackage: str, title: str) -> str:
    heading = f"``servoarm.{subpackage}``: {title}"
    lines = [heading, "=" * len(heading), ""]
    for module in modules_of(subpackage):
        lines += [f"``{module}``", "-" * (len(module) + 4), "", f".. automodule:: {module}", ""]
    return "\n".join(lines)


def api_index() -> str:
    lines = [
        "# API reference",
        "",
        "Every public name of servoarm's Python API, with its parameters, units and shapes, from",
        "the docstrings. The subpackages follow the block diagram (io ← kinematics ← model ← motion",
        "← drives ← twin ← studies ← cli): each imports only from those before it.",
        "",
        "```{toctree}",
        ":maxdepth: 2",
        "",
    ]
    lines += [f"api/{name}" for name in SUBPACKAGES]
    lines += ["```", ""]
    return "\n".join(lines)


def type_name(annotation) -> str:
    """A short readable name of a field's type (``list[float]``, ``DriveSpec``, ``'motor' | 'link'``)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        return " \\| ".join(repr(a) for a in args)
    if origin is typing.Annotated:
        return type_name(args[0])
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return " \\| ".join(type_name(a) for a in args)
    if origin is not None:
        inner = ", ".join(type_name(a) for a in args)
        return f"{getattr(origin, '__name__', str(origin))}[{inner}]"
    if annotation is type(None):
        return "null"
    return getattr(annotation, "__name__", str(annotation))


def nested_models(annotation) -> list[type]:
    """The pydantic models inside a field's type, for the tables that follow."""
    from pydantic import BaseModel

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in nested_models(a)]


def constraints(field) -> str:
    parts = []
    for item in field.metadata:
        for name, sign in (
            ("gt", ">"),
            ("ge", "≥"),
            ("lt", "<"),
            ("le", "≤"),
            ("min_length", "length ≥"),
            ("max_length", "length ≤"),
        ):
            value = getattr(item, name, None)
            if value is not None:
                parts.append(f"{sign} {value}")
    return ", ".join(parts)


def schema_tables(model: type) -> list[str]:
    """One table per model reachable from ``model``: field, type, required or default, constraints."""
    seen, order, queue = set(), [], [model]
    while queue:
        m = queue.pop(0)
        if m in seen:
            continue
        seen.add(m)
        order.append(m)
        for field in m.model_fields.values():
            queue += nested_models(field.annotation)
    lines = []
    for m in order:
        lines += [f"### `{m.__name__}`", ""]
        doc = (m.__doc__ or "").strip().splitlines()
        if doc:
            lines += [doc[0], ""]
        lines += ["| field | type | default | allowed |", "|---|---|---|---|"]
        for name, field in m.model_fields.items():
            key = field.alias or name
            default = "required" if field.is_required() else f"`{field.get_default(call_default_factory=True)!r}`"
            lines.append(f"| `{key}` | {type_name(field.annotation)} | {default} | {constraints(field)} |")
        lines.append("")
    return lines


def schemas_page() -> str:
    lines = [
        "# File schemas",
        "",
        "Generated from the pydantic models that validate each file kind, so that this page is what",
        "servoarm accepts. Units are SI and radians unless the file's `units` block says otherwise.",
        "The guides ([robot files](../robot-files.md), [task files](../task-files.md),",
        "[job files](../job-files.md), [sweep files](../sweep-files.md)) explain the fields with examples.",
        "",
    ]
    for title, module, name, fmt in SCHEMAS:
        model = getattr(importlib.import_module(module), name)
        lines += [f"## {title} (`format: {fmt}`)", ""] + schema_tables(model)
    return "\n".join(lines)


def cli_page() -> str:
    from servoarm.cli.main import build_parser

    parser = build_parser()
    lines = [
        "# Command line",
        "",
        "The help of every `servoarm` command, as the command prints it.",
        "",
        "```text",
        parser.format_help().rstrip(),
        "```",
        "",
    ]
    actions = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    for name, sub in actions[0].choices.items():
        lines += [f"## `servoarm {name}`", "", "```text", sub.format_help().rstrip(), "```", ""]
    return "\n".join(lines)


def write_pages(folder: Path) -> None:
    """Write every generated page into ``folder`` (``docs/generated``)."""
    for name, title in SUBPACKAGES.items():
        write_if_changed(folder / "api" / f"{name}.rst", api_page(name, title))
    write_if_changed(folder / "api.md", api_index())
    write_if_changed(folder / "schemas.md", schemas_page())
    write_if_changed(folder / "cli.md", cli_page())
