"""Study scripts behind the tables in docs/learning.md (each prints the command it ran)."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, out: Path, rect: tuple | None = None) -> list[Path]:
    """Write ``fig`` as ``out`` with the suffixes .png and .svg (folders made), close it;
    ``rect``: the part of the figure the axes fill (room for a legend or title above them)."""
    import matplotlib.pyplot as plt

    fig.tight_layout(rect=rect)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files = [out.with_suffix(".png"), out.with_suffix(".svg")]
    for f in files:
        fig.savefig(f, dpi=120)
    plt.close(fig)
    return files


def write_json(path: Path, obj) -> None:
    """``obj`` as strict JSON (NaN refused) at ``path`` (folders made)."""
    import json

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, allow_nan=False))
