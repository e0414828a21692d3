"""The files a study or a comparison leaves: its JSON (NaN as null), its Markdown, and pyplot if
the ``plot`` extra is there."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def write_json_and_markdown(doc: dict, markdown_text: str, out: Path, stem: str) -> dict[str, str]:
    """``out/stem.json`` and ``out/stem.md``; returns their paths by kind."""
    clean = json.loads(json.dumps(doc, default=str).replace("NaN", "null"))
    (out / f"{stem}.json").write_text(json.dumps(clean, indent=1) + "\n")
    (out / f"{stem}.md").write_text(markdown_text)
    return {"json": str(out / f"{stem}.json"), "markdown": str(out / f"{stem}.md")}


def optional_pyplot() -> Any | None:
    """matplotlib.pyplot on the Agg backend, or None without the plot extra."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt
