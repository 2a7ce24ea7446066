"""What every figure script shares: writing a figure as PNG and PDF."""

from __future__ import annotations

from pathlib import Path

FORMATS = ("png", "pdf")
# A PDF carries its creation date unless told not to; without it the same figure is the same
# bytes, so a redrawn committed figure shows in git only when it changed.
METADATA = {"png": None, "pdf": {"CreationDate": None}}


def save(fig, out_dir: str | Path, name: str, dpi: int = 130) -> list[Path]:
    """Write ``fig`` as OUT_DIR/NAME.png and .pdf; returns the paths, PNG first."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.{ext}" for ext in FORMATS]
    for p, ext in zip(paths, FORMATS):
        fig.savefig(p, dpi=dpi, metadata=METADATA[ext])
    return paths
