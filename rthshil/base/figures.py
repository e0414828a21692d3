"""The one figure writer: matplotlib on the Agg backend (the ``plot`` extra), and saving a figure.

Every figure rthshil writes (the paper's figures, sweeps' heat maps, studies, comparisons, the
latency check, the nonlinearity histograms) is made with :func:`pyplot` and finished with
:func:`save`: laid out, written as PNG, closed (no figure is left open in a long run).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .config import ConfigError


def pyplot(required: bool = True) -> Any | None:
    """``matplotlib.pyplot`` on the Agg backend. Without the plot extra: a :class:`ConfigError`
    saying how to install it, or None when the figure is optional (``required=False``)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # depends on the install
        if not required:
            return None
        raise ConfigError("figures need matplotlib: pip install 'rthshil[plot]'") from exc
    return plt


def save(fig: Any, path: str | Path, dpi: int = 120, layout: bool = True) -> Path:
    """Lay ``fig`` out, write it to ``path`` (its folder made) and close it; returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    if layout:
        fig.tight_layout()
    fig.savefig(p, dpi=dpi)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return p
