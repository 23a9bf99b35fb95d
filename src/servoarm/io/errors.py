"""The one exception type for user errors: the CLI prints its message without a traceback."""

import reprlib


class ServoarmError(ValueError):
    """A user error: bad input file, field, argument or value. The message names it."""


def shown(value, limit: int = 60) -> str:
    """`value` as a message may quote it: repr-quoted, so that control characters and terminal
    escapes print escaped (a name cannot fake a line of output), and cut to about `limit`."""
    try:
        text = repr(value)
    except RecursionError:  # a list nested too deep for repr: reprlib shows its first levels
        text = reprlib.repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


class ServoarmWarning(UserWarning):
    """A value that is allowed but implausible; the CLI prints it as one line 'warning: ...'."""
