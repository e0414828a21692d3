"""The one JSON writer: every file and stream rthshil writes as JSON is valid JSON.

JSON has no NaN or infinity. A figure that could not be computed (a NaN e_rms_rel of a trial cut
short, an infinite age of a force sample that never came) is written as ``null``, everywhere:
the commands' ``--json`` output, a sweep's ``points.jsonl`` and tables, a study's and a
comparison's files, and the monitor's HTTP API. NumPy scalars and arrays are written as numbers
and lists; anything else JSON does not know is written as its ``str``. A reader of rthshil's
JSON gets ``None`` where it would have got NaN.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .config import ConfigError


def clean(obj: Any) -> Any:
    """``obj`` with every non-finite float as None, NumPy values as Python ones, tuples as lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return clean(obj.tolist())
    if isinstance(obj, np.generic):
        return clean(obj.item())
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    return str(obj)


def dumps(obj: Any, indent: int | None = None) -> str:
    """Valid JSON text of ``obj`` (see :func:`clean`)."""
    return json.dumps(clean(obj), indent=indent, allow_nan=False)


def compact(obj: Any) -> str:
    """:func:`dumps` without spaces (a stream's events)."""
    return json.dumps(clean(obj), separators=(",", ":"), allow_nan=False)


def write_json(path: str | Path | None, data: Any, indent: int = 2) -> None:
    """``data`` as JSON to ``path``, or to stdout for None or '-'."""
    text = dumps(data, indent)
    if path in (None, "-"):
        print(text)
        return
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"--json {path}: is a folder, not a file")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text + "\n")
    except OSError as exc:
        raise ConfigError(f"--json {path}: cannot be written ({exc.strerror or exc})") from None


def write_json_and_markdown(doc: dict, markdown_text: str, out: Path, stem: str) -> dict[str, str]:
    """``out/stem.json`` and ``out/stem.md`` (a study's or a comparison's); returns their paths."""
    write_json(out / f"{stem}.json", doc, indent=1)
    (out / f"{stem}.md").write_text(markdown_text)
    return {"json": str(out / f"{stem}.json"), "markdown": str(out / f"{stem}.md")}
