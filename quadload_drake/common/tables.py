"""CSV tables of numbers, read and written by one set of rules.

A table is a header row naming its columns, then one row of numbers per sample (``t`` first by
convention). Reading (``read_table``): a UTF-8 file (a byte-order mark allowed), blank rows
skipped, each wanted column named exactly once in the header, every row as many fields as the
header, every wanted cell a finite number, except that a column listed as ``blank`` may leave a
cell empty (or write nan): a missing sample, NaN. Errors are :class:`InputError` naming the file,
the line and the column. Writing (``table_csv``): ``repr``-exact numbers (17 significant digits)
unless fewer are asked for, integer columns as integers.
"""

import csv
from pathlib import Path

import numpy as np

from quadload_drake.common.errors import InputError

__all__ = ["read_table", "table_csv"]


def read_table(path, wanted, blank=(), optional=(), hint=None) -> dict:
    """The columns ``wanted`` ({our name: the header's name}) of the CSV table at ``path``, as
    {our name: float array}; ``blank``: our names whose cells may be empty or nan (NaN);
    ``optional``: our names that may be absent from the header (then absent from the result);
    ``hint(name)``: text added to the error when a column is missing (e.g. how to map it)."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read {path}: {getattr(e, 'strerror', None) or e}") from None
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise InputError(f"{path} is empty: expected a header row {','.join(wanted.values())}")
    header = [h.strip() for h in rows[0]]
    separator = next(
        (
            name
            for sep, name in ((";", "semicolons"), ("\t", "tabs"))
            if len(header) == 1 and sep in header[0]
        ),
        None,
    )
    if separator:
        raise InputError(
            f"{path}: the header {rows[0][0]!r} is separated by {separator}, not "
            "commas: save the table as comma-separated CSV"
        )
    index = {}
    for name, head in wanted.items():
        if name in optional and head not in header:
            continue
        if header.count(head) != 1:
            problem = "appears twice in" if header.count(head) else "is missing from"
            raise InputError(
                f"{path}: column {head!r} {problem} the header "
                f"[{', '.join(header)}]{hint(name) if hint else ''}"
            )
        index[name] = header.index(head)
    data = rows[1:]
    if not data:
        raise InputError(f"{path} has a header but no data rows")
    values = {name: np.empty(len(data)) for name in index}
    for line, row in enumerate(data, start=2):
        if len(row) != len(header):
            raise InputError(
                f"{path}: line {line} has {len(row)} fields, the header has {len(header)}"
            )
        for name, i in index.items():
            cell = row[i].strip()
            where = f"{path}: line {line}, column {wanted[name]!r}"
            if not cell and name not in blank:
                raise InputError(f"{where}: an empty cell")
            try:
                v = float(cell) if cell else np.nan
            except ValueError:
                raise InputError(f"{where}: {cell!r} is not a number") from None
            if np.isinf(v) or (np.isnan(v) and name not in blank):
                raise InputError(f"{where}: {cell} is not finite")
            values[name][line - 2] = v
    return values


def table_csv(columns, digits=17, integers=(), rounded=None) -> str:
    """CSV text of ``columns`` ({header name: 1-D array}, in order), one row per sample, numbers
    to ``digits`` significant digits, the columns named in ``integers`` as integers, those in
    ``rounded`` ({name: decimals}) rounded so and written as the shortest text of the float
    (``repr``: 0.03, not 0.029999999999999999)."""
    names, rounded = list(columns), rounded or {}
    number = f"{{:.{digits}g}}".format
    formats = [
        (lambda v: str(int(v)))
        if name in integers
        else (lambda v, d=rounded[name]: repr(round(v, d)))
        if name in rounded
        else number
        for name in names
    ]
    table = zip(*(np.asarray(columns[name]).tolist() for name in names))
    lines = [",".join(names)]
    lines += [",".join(f(v) for f, v in zip(formats, row)) for row in table]
    return "\n".join(lines) + "\n"
