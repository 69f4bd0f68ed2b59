"""Comparing table files written by the synthetic tunnel and the processing (shared by tests).

The files hold 10 significant digits. Regenerated on another machine, a value that is round-off
around zero (|x| ~ 1e-14) or the 10th digit of another may differ (the summation order of the strip
model's sums), nothing more: headers must be equal, values equal to rtol 1e-9, atol 1e-12.
"""

from pathlib import Path

import numpy as np


def read_table(path):
    """(non-numeric lines: comments and header, numeric rows as an array) of a CSV table file."""
    text, rows = [], []
    for line in Path(path).read_text().splitlines():
        try:
            rows.append([float(v) for v in line.split(",")])
        except ValueError:
            text.append(line)
    return text, np.array(rows)


def assert_same_table(path, reference):
    """``path`` has ``reference``'s headers and, to the files' digits, its values."""
    (text, values), (text_ref, values_ref) = read_table(path), read_table(reference)
    assert text == text_ref, f"{Path(path).name}: header or comment lines differ"
    assert values.shape == values_ref.shape, f"{Path(path).name}: {values.shape} values, expected {values_ref.shape}"
    assert np.allclose(values, values_ref, rtol=1e-9, atol=1e-12), f"{Path(path).name}: values differ"
