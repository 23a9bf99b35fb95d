"""The public API (the names of servoarm.__all__ and the public methods of its classes) has
numpydoc docstrings: every parameter documented under Parameters, and a Returns section where
something is returned (numpydoc's own validation, the checks PR01, PR02, RT01 and GL08)."""

import inspect

import pytest
from numpydoc.validate import validate

import servoarm

CHECKS = {
    "GL08": "no docstring",
    "PR01": "a parameter not documented",
    "PR02": "an unknown parameter documented",
    "RT01": "no Returns section",
}


def public_api() -> list[str]:
    names = []
    for name in servoarm.__all__:
        obj = getattr(servoarm, name)
        names.append(f"{obj.__module__}.{name}")
        if inspect.isclass(obj):
            names += [
                f"{obj.__module__}.{name}.{member}"
                for member, value in vars(obj).items()
                if not member.startswith("_")
                and (inspect.isfunction(value) or isinstance(value, (property, classmethod, staticmethod)))
            ]
    return names


@pytest.mark.parametrize("name", public_api())
def test_public_names_have_numpydoc_sections(name):
    problems = [f"{code} ({CHECKS[code]}): {message}" for code, message in validate(name)["errors"] if code in CHECKS]
    assert not problems, "\n".join(problems)
