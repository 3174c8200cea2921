"""The one matplotlib set-up behind every figure: a ``Figure`` of an exact size in pixels on
an Agg canvas, and the writer of its PNG and its PDF.

No pyplot: a ``Figure`` built directly never picks a GUI backend, never needs a display and
keeps no global list of open figures, so a benchmark drawing hundreds of them leaks none.
Only the drawing tools import this module (``plot``, ``charts``); the agents, the world and
the in-process runner never do.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.typing import RcKeyType

DPI = 100  # [px per inch]: a figure of W x H px is W/100 x H/100 inches
PX = 72 / DPI  # [pt per px]: matplotlib sizes lines and markers in points

STYLE: dict[RcKeyType, Any] = {
    "font.size": 8.0,  # [pt]
    "axes.titlesize": 9.0,
    "legend.fontsize": 7.5,
    "axes.linewidth": 0.8,
    "pdf.fonttype": 42,  # TrueType in the PDF: text stays text in a paper's editor
}


@contextmanager
def figure(width_px: int, height_px: int) -> Iterator[Figure]:
    """A blank ``width_px`` x ``height_px`` figure under ``STYLE``; draw and ``save`` inside
    the ``with`` (the PDF writer reads the style when it saves)."""
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(width_px / DPI, height_px / DPI), dpi=DPI, facecolor="white")
        FigureCanvasAgg(fig)
        yield fig


def save(fig: Figure, png: Path) -> Path:
    """``png`` and, beside it, the same figure as a vector PDF (``paths.png`` ->
    ``paths.pdf``). The PNG keeps the figure's exact pixel size (no tight bounding box), so a
    point's pixel is known from the layout; the PDF carries no date, so the same figure gives
    the same file."""
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=DPI, format="png")
    fig.savefig(png.with_suffix(".pdf"), format="pdf", metadata={"CreationDate": None})
    return png
