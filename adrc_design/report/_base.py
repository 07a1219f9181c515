"""The objects report sections are made of (kept apart so that sections can import them)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ReportFigure", "Section", "ReportContext"]


@dataclass(frozen=True)
class ReportFigure:
    """One figure of a section.

    Attributes
    ----------
    name : str
        File-name stem (``[a-z0-9_-]``), unique within the section.
    caption : str
        Caption shown under the figure.
    source : str
        Where the figure comes from (function and inputs), shown in the report.
    figure : matplotlib.figure.Figure
        The figure (not shown; rendered to PNG by the framework).
    """

    name: str
    caption: str
    source: str
    figure: Any = field(repr=False, compare=False)


@dataclass(frozen=True)
class Section:
    """A built report section.

    Attributes
    ----------
    title : str
        Heading.
    html : str
        Body HTML (escaped by the section; tables, paragraphs); figures are appended after it.
    figures : tuple of ReportFigure
        Its figures, in order.
    summary : dict
        JSON-safe results for ``summary.json`` under the section key.
    alerts : tuple of str
        Findings a reader must see first (an unstable loop, a saturated or diverged run): shown
        at the top of the report and listed in ``summary.json`` under ``"alerts"``.
    """

    title: str
    html: str
    figures: tuple = ()
    summary: dict = field(default_factory=dict)
    alerts: tuple = ()


@dataclass(frozen=True)
class ReportContext:
    """What sections receive.

    Attributes
    ----------
    config : adrc_design.config.Config
        The validated configuration.
    design : LADRCDesign
        ``config.design``.
    plant : LTI
        ``config.plant.lti(design)``.
    out_dir : pathlib.Path
        Output directory.
    cache : dict
        Results shared between sections (``"<section>.<name>"`` keys).
    progress : callable
        ``progress(message)`` prints a progress line on stderr.
    case : adrc_design.case.Case
        ``config.case``: what the time-domain, tuning and population sections study.
    """

    config: Any
    design: Any
    plant: Any
    out_dir: Path
    cache: dict = field(default_factory=dict, repr=False, compare=False)
    progress: Callable[[str], None] = field(default=lambda msg: None, repr=False, compare=False)
    case: Any = field(default=None, repr=False, compare=False)
