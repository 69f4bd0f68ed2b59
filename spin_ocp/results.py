"""Writing results: JSON (unit-suffixed keys), CSV time series, and safe output folders.

Nothing a user already has is overwritten unasked: :func:`output_dir` refuses a folder that
already holds any of the files a command is about to write, unless ``force`` is true.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np


class OutputExistsError(FileExistsError):
    """The output folder already holds files this command would overwrite."""


def output_dir(path, names=(), force=False) -> Path:
    """Create ``path`` if needed; refuse if any of ``names`` exists there and ``force`` is false."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputExistsError(f"{path} exists and is not a folder; choose another --out")
    clash = [n for n in names if (path / n).exists()]
    if clash and not force:
        raise OutputExistsError(f"{path} already holds {clash}; choose another --out or pass --force to overwrite")
    path.mkdir(parents=True, exist_ok=True)
    return path


def jsonable(obj):
    """Convert numpy scalars/arrays, complex numbers and paths to JSON-friendly values (NaN -> None)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": jsonable(float(obj.real)), "im": jsonable(float(obj.imag))}
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path, data) -> Path:
    """Write ``data`` as indented JSON (see :func:`jsonable`)."""
    path = Path(path)
    path.write_text(json.dumps(jsonable(data), indent=2) + "\n")
    return path


def write_csv(path, columns: dict) -> Path:
    """Write equal-length columns (name -> 1-D array) as CSV; names should carry units."""
    path = Path(path)
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in data:
            w.writerow([f"{v:.10g}" for v in row])
    return path
