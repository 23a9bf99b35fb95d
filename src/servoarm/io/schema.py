"""The building blocks of servoarm's file schemas (pydantic): a strict base model and the
constrained number and text types that robot, task, job, sweep and column-map files share."""

from __future__ import annotations

import unicodedata
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, FiniteFloat, field_validator

Positive = Annotated[FiniteFloat, Field(gt=0)]
NonNegative = Annotated[FiniteFloat, Field(ge=0)]

MAGNITUDE_LIMIT = 1e9  # larger numbers in a robot or task file are no physical data (and overflow)


def _check_magnitude(value):
    if isinstance(value, float) and abs(value) > MAGNITUDE_LIMIT:
        raise ValueError(f"{value!r} is beyond +-{MAGNITUDE_LIMIT:g}, no physical value")
    if isinstance(value, list):
        for v in value:
            _check_magnitude(v)
    return value


def _without_control_characters(text: str) -> str:
    # A name is printed to terminals and reports: a line break or an escape would fake output.
    if any(unicodedata.category(c).startswith("C") for c in text):
        raise ValueError("must not hold control characters (line breaks, tabs, terminal escapes)")
    return text


Text = Annotated[str, AfterValidator(_without_control_characters)]  # a name or description


class Strict(BaseModel):
    """The base of every file schema: unknown fields refused, values frozen, magnitudes bounded."""

    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)

    @field_validator("*", mode="after")
    @classmethod
    def _physical_magnitude(cls, value):
        return _check_magnitude(value)
