"""Tables as text: the cells as the HTML report shows them (floats to 5 significant digits, a
dash for no value), in right-aligned columns, for what the command line prints."""

from __future__ import annotations


def cell(value, none: str = "–") -> str:
    """One table cell as text.

    Parameters
    ----------
    value : float, int, str or None
        The value; floats are shown with 5 significant digits.
    none : str
        What stands for None (no value, e.g. not settled).

    Returns
    -------
    str
    """
    if isinstance(value, float):
        return f"{value:.5g}"
    return none if value is None else str(value)


def text_table(header: list[str], rows: list[list], none: str = "-") -> list[str]:
    """The rows under their header, each column aligned to its widest cell: the first (the rows'
    labels) to the left, the others to the right.

    Parameters
    ----------
    header : list of str
        The column names.
    rows : list of list
        The rows, one value per column (see cell); a row None is shown as "..." in every column.
    none : str
        What stands for a value None.

    Returns
    -------
    list of str
        The lines, header first, without line ends.
    """
    cells = [[cell(v, none) for v in row] if row is not None else ["..."] * len(header) for row in rows]
    width = [max([len(h)] + [len(c[i]) for c in cells]) for i, h in enumerate(header)]

    def line(row):
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(row, width))).rstrip()

    return [line(header)] + [line(row) for row in cells]
