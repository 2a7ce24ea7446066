"""What the theory figures share (``paper_figures.theory``, ``paper_figures.testbed``)."""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lmclsvi import analysis

ALG3 = "lmc-lsvi"           # the agent every theory figure draws first


def figure(*size) -> Figure:
    """A constrained-layout figure of ``size`` inches on the Agg canvas (no display)."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def agent_label(g: analysis.Group) -> str:
    """A group's curve name: its label without the study ("T:lmc-lsvi" -> "lmc-lsvi")."""
    return g.label.split(":", 1)[1]


def study(groups, name):
    """The groups of study ``name``."""
    return [g for g in groups if g.study == name]
