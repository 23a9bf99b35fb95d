"""The sweep file's schema, the dotted field paths into a job, and the values each block of
variations gives (grids, zipped lists, seeded random samples). See servoarm.studies.sweep."""

from __future__ import annotations

import copy
import itertools
import statistics
import types
import typing
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, Field, FiniteFloat, model_validator
from pydantic.fields import FieldInfo

from ..io.schema import Strict, Text


FORMAT = "servoarm-sweep/1"
MAX_RUNS = 1_000_000

# The summary values of one run, each a column of the dataset: (name, float or int).
VALUES = (
    ("duration_s", float),
    *((f"{kind}_deviation_{axis}_mm", float) for kind in ("max", "rms") for axis in "xyz"),
    ("max_distance_mm", float),
    ("max_orientation_deviation_deg", float),
    ("rms_orientation_deviation_deg", float),
    ("peak_start_deviation_mm", float),
    ("max_overshoot_mm", float),
    ("final_settling_time_s", float),
    *((f"peak_motor_torque{j}_Nm", float) for j in range(1, 7)),
    ("limits_reached", int),
)
VALUE_NAMES = tuple(name for name, _ in VALUES)


Bounds = Annotated[list[Union[FiniteFloat, list[FiniteFloat]]], Field(min_length=2, max_length=2)]
DISTRIBUTIONS = ("uniform", "log_uniform", "normal", "integers", "choice")


def bounds(pair: list) -> tuple[np.ndarray, np.ndarray]:
    """[low, high] (numbers, or lists of one length) as two arrays of one shape."""
    try:
        return np.broadcast_arrays(np.asarray(pair[0], float), np.asarray(pair[1], float))
    except ValueError:
        raise ValueError(f"{pair}: give two numbers, or two lists of one length") from None


class DistributionSpec(Strict):
    """One random field: exactly one of uniform [low, high], log_uniform [low, high] (low > 0),
    normal [mean, standard deviation], integers [low, high] (both included), choice [values].
    Bounds may be lists (one draw per element, e.g. for a pose)."""

    uniform: Optional[Bounds] = None
    log_uniform: Optional[Bounds] = None
    normal: Optional[Bounds] = None
    integers: Optional[Annotated[list[int], Field(min_length=2, max_length=2)]] = None
    choice: Optional[Annotated[list[Any], Field(min_length=1)]] = None

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in DISTRIBUTIONS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {', '.join(DISTRIBUTIONS)}")
        if given[0] == "choice":
            return self
        pair = getattr(self, given[0])
        lo, hi = bounds(pair)
        if given[0] == "normal" and np.any(hi < 0):
            raise ValueError(f"normal {pair}: the standard deviation must not be negative")
        if given[0] != "normal" and np.any(lo > hi):
            raise ValueError(f"{given[0]} {pair}: low must not be above high")
        if given[0] == "log_uniform" and np.any(lo <= 0):
            raise ValueError(f"log_uniform {pair}: low must be above 0")
        return self


class RandomSpec(Strict):
    seed: Annotated[int, Field(ge=0)]
    samples: Annotated[int, Field(ge=1, le=MAX_RUNS)]
    fields: Annotated[dict[str, DistributionSpec], Field(min_length=1)]


class BlockSpec(Strict):
    """One block of variations: a grid (every combination), zipped lists (equal lengths, walked
    together) or random samples."""

    grid: Optional[Annotated[dict[str, Annotated[list[Any], Field(min_length=1)]], Field(min_length=1)]] = None
    zip: Optional[Annotated[dict[str, Annotated[list[Any], Field(min_length=1)]], Field(min_length=1)]] = None
    random: Optional[RandomSpec] = None

    @model_validator(mode="after")
    def _one(self):
        if sum(x is not None for x in (self.grid, self.zip, self.random)) != 1:
            raise ValueError("give exactly one of 'grid', 'zip' or 'random'")
        if self.zip is not None and len({len(v) for v in self.zip.values()}) > 1:
            lengths = {k: len(v) for k, v in self.zip.items()}
            raise ValueError(f"the lists of a 'zip' must have one length, not {lengths}")
        return self


class SweepSpec(Strict):
    format: Literal["servoarm-sweep/1"]
    name: Text = ""
    job: Union[Annotated[str, Field(min_length=1)], dict[str, Any]]
    vary: Annotated[list[BlockSpec], Field(min_length=1)]
    plot_values: Annotated[list[Literal[VALUE_NAMES]], Field(min_length=1)] = (  # type: ignore[valid-type]
        ["max_distance_mm", "max_orientation_deviation_deg"]
    )


# Field paths into a job


def parse_path(text: str) -> tuple[str, ...]:
    """'controller.axes[0].K_v' or 'controller.axes.0.K_v' as ('controller', 'axes', '0', 'K_v')."""
    parts = tuple(text.replace("[", ".").replace("]", "").split("."))
    if not text or any(p == "" for p in parts):
        raise ValueError(f"'{text}' is no field path (names and list indices joined by dots)")
    return parts


def _unwrap(annotation, metadata=()) -> tuple[Any, Optional[int]]:
    """A field's type without Optional and Annotated, and its fixed length (None if it has none)."""
    meta = list(metadata)
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation, *extra = typing.get_args(annotation)
            meta += extra
        elif origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(args) != 1:
                return annotation, None
            annotation = args[0]
        else:
            break
    meta += [m for info in meta if isinstance(info, FieldInfo) for m in info.metadata]
    lo = max((m.min_length for m in meta if hasattr(m, "min_length")), default=None)
    hi = min((m.max_length for m in meta if hasattr(m, "max_length")), default=None)
    return annotation, (hi if lo is not None and lo == hi else None)


def _step(kind, length: Optional[int], part: str, here, where: str):
    """One part of a path: its key into `here` (a mapping or a list of the type `kind`, of
    fixed `length` or None) and the type and fixed length of what it leads to."""
    if isinstance(kind, type) and issubclass(kind, BaseModel):
        if part not in kind.model_fields:
            raise ValueError(f"'{part}' is no field of {where} (allowed: {', '.join(kind.model_fields)})")
        info = kind.model_fields[part]
        return (part, *_unwrap(info.annotation, info.metadata))
    if typing.get_origin(kind) is list:
        if not part.isdigit():
            raise ValueError(f"{where} is a list: '{part}' is no index (0, 1, ...)")
        size = length if length is not None else len(here)
        if int(part) >= size:
            raise ValueError(f"{where} has {size} entries: index {part} is beyond them")
        return (int(part), *_unwrap(typing.get_args(kind)[0]))
    if typing.get_origin(kind) is dict:
        return (part, *_unwrap(typing.get_args(kind)[1]))
    raise ValueError(f"{where} is a single value: it has no field '{part}'")


def place(data: dict, parts: tuple[str, ...], value, model: type[BaseModel]) -> None:
    """Set the field at `parts` of the mapping `data` (a `model` as read from YAML) to `value`,
    making the mappings and fixed-length lists on the way that `data` leaves out. Raises
    ValueError naming the part of the path that `model` does not have."""
    here, kind, length = data, model, None
    for i, part in enumerate(parts):
        key, kind, length = _step(kind, length, part, here, ".".join(parts[:i]) or "the job")
        if i == len(parts) - 1:
            here[key] = copy.deepcopy(value)
            return
        child = here[key] if isinstance(here, list) or key in here else None
        if not isinstance(child, (dict, list)):  # left out (or null) in the job: made here
            child = ([None] * (length or 0)) if typing.get_origin(kind) is list else {}
            here[key] = child
        here = child


def flatten(value, prefix: str) -> dict[str, Any]:
    """A parameter value as scalar columns named by their dotted paths ('task.start.pose.0', ...)."""
    if isinstance(value, dict):
        return {k: v for key, item in value.items() for k, v in flatten(item, f"{prefix}.{key}").items()}
    if isinstance(value, list):
        return {k: v for i, item in enumerate(value) for k, v in flatten(item, f"{prefix}.{i}").items()}
    return {prefix: value}


# Variations


def _unit_draws(rng: np.random.Generator, n: int) -> np.ndarray:
    """n numbers in (0, 1) from the generator's raw 64-bit stream (which numpy keeps stable
    across versions, unlike its distributions)."""
    raw = rng.bit_generator.random_raw(n).astype(np.uint64)
    return ((raw >> np.uint64(11)).astype(float) + 0.5) * 2.0**-53


def _draw(spec: DistributionSpec, rng: np.random.Generator):
    """One sample of a random field: a float, an int, a list of them, or one of the choices."""
    if spec.choice is not None:
        return copy.deepcopy(spec.choice[int(_unit_draws(rng, 1)[0] * len(spec.choice))])
    kind = next(k for k in DISTRIBUTIONS if getattr(spec, k) is not None)
    a, b = bounds(getattr(spec, kind))
    u = _unit_draws(rng, a.size).reshape(a.shape)
    if kind == "uniform":
        x = a + (b - a) * u
    elif kind == "log_uniform":
        x = np.exp(np.log(a) + (np.log(b) - np.log(a)) * u)
    elif kind == "normal":
        x = np.array(
            [statistics.NormalDist(m, s).inv_cdf(p) if s > 0 else m for m, s, p in zip(a.ravel(), b.ravel(), u.ravel())]
        ).reshape(a.shape)
    else:
        x = np.minimum(np.floor(a + (b - a + 1) * u), b).astype(int)
    return x.tolist()


def block_values(block: BlockSpec) -> list[dict[str, Any]]:
    """The parameter sets of one block, each {field path: value}, in a stable order."""
    if block.grid is not None:
        names = list(block.grid)
        return [dict(zip(names, combo)) for combo in itertools.product(*block.grid.values())]
    if block.zip is not None:
        return [dict(zip(block.zip, values)) for values in zip(*block.zip.values())]
    rng = np.random.Generator(np.random.PCG64(block.random.seed))
    return [{name: _draw(dist, rng) for name, dist in block.random.fields.items()} for _ in range(block.random.samples)]
