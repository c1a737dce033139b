"""Plain-text tables: CSV files of named columns."""

from __future__ import annotations

import csv

import numpy as np


def write_columns_csv(path, columns: dict) -> None:
    """Write equal-length columns ``{name: array}`` as a CSV file with a header line."""
    names = list(columns)
    data = [np.asarray(columns[name], dtype=float).ravel() for name in names]
    lengths = {col.size for col in data}
    if len(lengths) > 1:
        raise ValueError(f"columns differ in length: {sorted(lengths)}")
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        for row in zip(*data):
            writer.writerow([repr(float(x)) for x in row])
