"""Study scripts behind the tables in docs/learning.md (each prints the command it ran)."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, out: Path) -> list[Path]:
    """Write ``fig`` as ``out`` with the suffixes .png and .svg (folders made), close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files = [out.with_suffix(".png"), out.with_suffix(".svg")]
    for f in files:
        fig.savefig(f, dpi=120)
    plt.close(fig)
    return files
