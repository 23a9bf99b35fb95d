"""Every YAML file servoarm reads (robots, tasks, jobs, sweeps and the files later kinds add)
goes through here: one safe, bounded loader, and messages that name file, line and field.

Bounds, so that a hostile file is refused fast, in one message, before it costs memory or time:
the file's size (MAX_BYTES), the nesting depth (MAX_DEPTH), the number of aliases (MAX_ALIASES)
and the number of values the document holds once its aliases are expanded (MAX_VALUES; an
"alias bomb" of nine levels of nine aliases would expand to 9^9). Merge keys (``<<: *anchor``)
are supported: the keys written beside them win, as YAML says. A file that is not of the kind
asked for (no ``format: <its format>``) is refused without quoting any of its content.
"""

from __future__ import annotations

from collections.abc import Hashable
from pathlib import Path

import yaml
from pydantic import ValidationError

from .errors import ServoarmError, shown

MAX_BYTES = 1024 * 1024  # a bundled robot file is about 5 kB; PyYAML parses some 200 kB/s
MAX_DEPTH = 64
MAX_ALIASES = 10_000
MAX_VALUES = 500_000


class _Refused(yaml.YAMLError):
    """A bound exceeded; `problem` and `problem_mark` as PyYAML's own errors have them."""

    def __init__(self, problem: str, mark):
        super().__init__(problem)
        self.problem, self.problem_mark = problem, mark


try:
    from yaml._yaml import CParser as _Parser  # libyaml's scanner and parser: four times faster
except ImportError:  # a PyYAML built without libyaml

    class _Parser(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser):
        def __init__(self, stream):
            yaml.reader.Reader.__init__(self, stream)
            yaml.scanner.Scanner.__init__(self)
            yaml.parser.Parser.__init__(self)


class _Loader(yaml.composer.Composer, _Parser, yaml.constructor.SafeConstructor, yaml.resolver.Resolver):
    """Safe YAML without implicit booleans (so `yes` or `true` is no number), without
    duplicate keys (which YAML would let the last one win), and within the bounds above.
    PyYAML's composer (in Python, first in the order of bases) builds the nodes from the
    parser's events, so that it checks the bounds as it goes, before a deep or aliased document
    costs memory or stack."""

    def __init__(self, stream):
        _Parser.__init__(self, stream)
        yaml.composer.Composer.__init__(self)
        yaml.constructor.SafeConstructor.__init__(self)
        yaml.resolver.Resolver.__init__(self)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _Refused(f"more than {MAX_ALIASES} aliases", self.peek_event().start_mark)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Refused(f"nested deeper than {MAX_DEPTH} levels", self.peek_event().start_mark)
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # merged keys may be overridden by those written here
            key = self.construct_object(key_node, deep=deep)
            if not isinstance(key, Hashable):
                raise yaml.constructor.ConstructorError(
                    None, None, "a key must be a single value, not a list or mapping", key_node.start_mark
                )
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {shown(key)}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}


def _expanded_size(root) -> int:
    """How many values the node graph holds with every alias expanded (a shared node counts
    each time it is used), computed without expanding it: depth is bounded by the loader."""
    sizes: dict[int, int] = {}

    def size(node) -> int:
        key = id(node)
        if sizes.get(key) == 0:
            raise _Refused("an alias inside the value it names (a value that holds itself)", node.start_mark)
        if key not in sizes:
            sizes[key] = 0  # being counted
            if isinstance(node, yaml.MappingNode):
                sizes[key] = 1 + sum(size(k) + size(v) for k, v in node.value)
            elif isinstance(node, yaml.SequenceNode):
                sizes[key] = 1 + sum(size(v) for v in node.value)
            else:
                sizes[key] = 1
        return sizes[key]

    return size(root)


def _not_valid(exc: yaml.YAMLError, source: str, text: str) -> ServoarmError:
    if isinstance(exc, yaml.reader.ReaderError):  # no line; its position counts bytes in libyaml
        bad = text.find(chr(exc.character))  # both readers stop at the first character they refuse
        where = f"{source}:{len((text[:bad] + '.').splitlines())}" if bad >= 0 else source
        return ServoarmError(f"{where}: not valid YAML (character U+{exc.character:04X}, which YAML does not allow)")
    mark = getattr(exc, "problem_mark", None)
    where = f"{source}:{mark.line + 1}" if mark else source
    problem = getattr(exc, "problem", None) or exc
    if problem == "exceeded maximum nesting depth":  # libyaml's bound, which its look-ahead can meet before ours
        problem = f"nested deeper than {MAX_DEPTH} levels"
    return ServoarmError(f"{where}: not valid YAML ({problem})")


def _compose(text: str, source: str):
    """The checked node graph of `text` (None for an empty document), and its loader."""
    try:
        loader = _Loader(text)  # its reader refuses control characters at once
    except yaml.YAMLError as exc:
        raise _not_valid(exc, source, text) from None
    try:
        root = loader.get_single_node()
        if root is not None and _expanded_size(root) > MAX_VALUES:
            raise _Refused(f"more than {MAX_VALUES} values once its aliases are expanded", root.start_mark)
        return root, loader
    except yaml.YAMLError as exc:
        loader.dispose()
        raise _not_valid(exc, source, text) from None


def load_yaml(text: str, source: str):
    """Parse YAML text safely and within the bounds; errors name `source` and the line."""
    root, loader = _compose(text, source)
    try:
        return None if root is None else loader.construct_document(root)
    except yaml.YAMLError as exc:
        raise _not_valid(exc, source, text) from None
    finally:
        loader.dispose()


def yaml_line_numbers(text: str) -> dict[tuple, int]:
    """Map each key path of a YAML document to its 1-based line (the first use of a node that
    an alias repeats)."""
    lines: dict[tuple, int] = {}
    visited: set[int] = set()

    def walk(node, path):
        lines[path] = node.start_mark.line + 1
        if id(node) in visited:
            return
        visited.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                walk(value, path + (key.value,))
                lines[path + (key.value,)] = key.start_mark.line + 1
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, path + (i,))

    try:
        root, loader = _compose(text, "")
    except ServoarmError:
        return lines
    loader.dispose()
    if root is not None:
        walk(root, ())
    return lines


def describe_error(error: dict, source: str, lines: dict[tuple, int]) -> str:
    """One pydantic error as 'SOURCE:LINE: field 'a.b[2]' = value: why'."""
    loc = tuple(p for p in error["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    field = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in loc).replace(".[", "[") or "(top level)"
    line = next((lines[loc[:n]] for n in range(len(loc), -1, -1) if loc[:n] in lines), None)
    where = f"{source}:{line}" if line else source
    msg = error["msg"].removeprefix("Value error, ")
    if error["type"] in ("missing",):
        return f"{where}: field {shown(field)} is required"
    if error["type"] == "extra_forbidden":
        return f"{where}: field {shown(field)} is not allowed here"
    value = error.get("input")
    return (
        f"{where}: field {shown(field)}"
        + ("" if isinstance(value, (dict, list)) else f" = {shown(value)}")
        + f": {msg}"
    )


def validate_mapping(model, data, source: str, text: str | None = None):
    """`data` (as read from YAML) as `model` (a pydantic model); errors name `source`, the
    field and, given the YAML `text`, the line."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = yaml_line_numbers(text) if text is not None else {}
        raise ServoarmError("\n".join(describe_error(e, source, lines) for e in exc.errors())) from None


def check_format(data, source: str, kind: str, format_: str) -> None:
    """`data` must be a mapping whose `format` is `format_`; the message quotes none of the
    file's content unless it says it is a servoarm file of another format."""
    found = data.get("format") if isinstance(data, dict) else None
    if found == format_:
        return
    if isinstance(found, str) and found.startswith("servoarm-") and found.isprintable() and len(found) < 40:
        raise ServoarmError(f"{source}: field 'format' = {found!r}: a {kind} file has 'format: {format_}'")
    raise ServoarmError(f"{source}: not a {kind} file: it has no 'format: {format_}'")


def validate_yaml(model, text: str, source: str, kind: str, format_: str):
    """The YAML text as `model` (a pydantic model with a `format` field); errors name
    `source`, the line and the field."""
    data = load_yaml(text, source)
    check_format(data, source, kind, format_)
    return validate_mapping(model, data, source, text)


def read_text_file(path, kind: str, max_bytes: int = MAX_BYTES) -> str:
    """A UTF-8 text file (a byte-order mark allowed) of at most `max_bytes`, or one message
    naming it."""
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise ServoarmError(f"{path}: cannot read {kind} file ({exc.strerror})") from None
    if len(data) > max_bytes:
        raise ServoarmError(f"{path}: larger than {max_bytes // (1024 * 1024)} MiB, too large for a {kind} file")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ServoarmError(f"{path}: not a UTF-8 text file") from None


def read_spec(path, model, kind: str, format_: str):
    """Read the YAML file `path` of `kind` (e.g. "robot") as `model` (a pydantic model whose
    files carry ``format: <format_>``), within the bounds, with messages as validate_yaml."""
    return validate_yaml(model, read_text_file(path, kind), str(Path(path)), kind, format_)
