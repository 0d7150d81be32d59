"""JSON as the project writes it: plain values only, and never a NaN or Infinity token.

Python's json writes ``NaN`` by default, which is no JSON and which other readers reject. A
missing number is ``null`` here; where the reason matters, the writer puts it beside the value.
Light on purpose (no torch): tools that only write a table of numbers import it.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path


def finite(obj):
    """``obj`` with numpy scalars and arrays as numbers and lists, paths as strings, tuples as
    lists and every non-finite number as None."""
    import numpy as np

    if isinstance(obj, dict):
        return {k if isinstance(k, (str, int)) else str(k): finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite(obj.tolist())
    if isinstance(obj, np.generic):
        return finite(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj, **kwargs) -> str:
    """``json.dumps`` of ``finite(obj)``; anything else that is no JSON value is written as its str."""
    kwargs.setdefault("default", str)
    return json.dumps(finite(obj), allow_nan=False, **kwargs)


def write(path: str | os.PathLike, obj, indent: int | None = 2) -> Path:
    """Write ``obj`` to ``path`` whole or not at all (a temporary file renamed over it)."""
    path = Path(path)
    text = dumps(obj, indent=indent) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path
