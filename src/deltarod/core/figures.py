"""How deltarod draws: matplotlib without a display (the Agg backend), the legs' colours, and figures saved as
PNG atomically. The figures themselves are made where their data is (the report's in
:mod:`deltarod.reporting.plots`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .files import atomic_path  # noqa: E402

LEG_COLORS = ("tab:blue", "tab:orange", "tab:green")
AXES = ("x", "y", "z")


def save_all(figures, directory) -> dict[str, str]:
    """Make and save each (name, caption, make) as ``directory/name.png``; return {name: caption}."""
    captions = {}
    for name, caption, make in figures:
        save(make(), Path(directory) / f"{name}.png")
        captions[name] = caption
    return captions


def save(fig, path) -> None:
    """Save a figure as PNG atomically and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
