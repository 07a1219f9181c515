"""The ``adrc-design report``: a self-contained HTML report built from sections.

A section is a module with a function ``build(ctx: ReportContext) -> Section``.  Register it
with **one line** in :data:`SECTIONS` (key -> that function); sections run in that order
and may share results through ``ctx.cache`` (e.g. the frequency section stores its
:class:`analysis.Margins` under ``"frequency.margins"``).

The report directory gets

* ``index.html``: one file, figures embedded as base64 PNG, inline CSS, no scripts and no
  external links (opens offline),
* ``summary.json``: ``{"config": ..., "<section key>": <section summary>, ...}``, JSON-safe
  (``"inf"`` for infinity, ``null`` for quantities that do not exist),
* ``figures/<section>-<name>.png``: every figure as a file.

This package imports matplotlib only while building figures.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from analysis import json_safe

from adrc_design.config import Config, default_config, load_config
from adrc_design.outputs import atomic_dir, check_output_dir

from . import frequency, population, timedomain, tuning, wordlength
from ._base import ReportContext, ReportFigure, Section
from ._html import render_page, save_figures

__all__ = [
    "SECTIONS",
    "OPTIONAL_SECTIONS",
    "Section",
    "ReportFigure",
    "ReportContext",
    "ReportResult",
    "build_report",
]

#: section key -> the function building it; the report shows them in this order
SECTIONS: dict[str, Callable[[ReportContext], Section]] = {
    "frequency": frequency.build,
    "timedomain": timedomain.build,
    "tuning": tuning.build,
    "wordlength": wordlength.build,
    "population": population.build,
}

#: sections built only on request (``sections=[...]``; ``adrc-design report --tune``)
OPTIONAL_SECTIONS: tuple[str, ...] = ("tuning", "wordlength", "population")


@dataclass(frozen=True)
class ReportResult:
    """Paths written by :func:`build_report` and the sections built."""

    out_dir: Path
    index_html: Path
    summary_json: Path
    figure_files: tuple
    sections: tuple = field(repr=False)
    summary: dict = field(repr=False, default_factory=dict)


def _loop_alerts(m) -> tuple:
    """What a reader must see first about the analysed loop (nothing when all is well)."""
    if m is None:
        return ()
    out = []
    if getattr(m, "reliable", True) is False or m.closed_loop_stable is None:
        out.append("the stability verdict is " + ("not decided by the data" if getattr(
            m, "source", "model") == "measured" else "numerically unreliable") + ": "
                   + ("; ".join(getattr(m, "reliability_notes", ())) or "see the frequency section"))
    elif m.closed_loop_stable is False:
        out.append("the closed loop of this design on this plant is UNSTABLE: its margins are "
                   "not margins, and the time-domain figures describe a diverging or saturated "
                   "loop")
    return tuple(out)


def build_report(config=None, out_dir="report", *, sections=None, quiet: bool = False,
                 dpi: int = 110, out_option: str = "out_dir", force: bool = False) -> ReportResult:
    """Build the report into ``out_dir``.

    Parameters
    ----------
    config : Config, str or Path, optional
        A validated :class:`adrc_design.config.Config`, a TOML file, or None for
        :func:`adrc_design.config.default_config`.
    out_dir : str or Path, optional
        Output directory (created), default ``report``.
    sections : sequence of str, optional
        Keys of :data:`SECTIONS` to build (default all but :data:`OPTIONAL_SECTIONS`); they
        are built in registry order.
    quiet : bool, optional
        No progress on stderr.
    dpi : int, optional
        Resolution of the PNG figures.
    out_option : str, optional
        How the caller names ``out_dir`` in messages (the CLI passes ``"--out"``).
    force : bool, optional
        Write into an ``out_dir`` that holds files the report did not write, keeping them
        (:func:`adrc_design.outputs.atomic_dir`); by default such a folder is refused.

    Returns
    -------
    ReportResult
    """
    if config is None:
        config = default_config()
    elif isinstance(config, (str, Path)):
        config = load_config(config)
    elif not isinstance(config, Config):
        raise TypeError(
            f"config must be a Config, a TOML path or None, got {type(config).__name__}")
    wanted = [k for k in SECTIONS if k not in OPTIONAL_SECTIONS] if sections is None else list(sections)
    for k in wanted:
        if k not in SECTIONS:
            raise ValueError(f"unknown report section {k!r} (known: {', '.join(SECTIONS)})")
    keys = [k for k in SECTIONS if k in wanted]
    if not isinstance(dpi, int) or dpi < 30:
        raise ValueError(f"dpi must be an integer >= 30, got {dpi!r}")
    out = Path(out_dir)
    # refuse an unusable folder before any work (the message names the caller's option)
    check_output_dir(out, out_option, verb="report", force=force)

    def progress(msg: str) -> None:
        if not quiet:
            # one write per line: the tuning section's starts report from forked processes
            sys.stderr.write(f"report: {msg}\n")
            sys.stderr.flush()

    ctx = ReportContext(config=config, design=config.design, plant=config.plant.lti(config.design),
                        out_dir=out, progress=progress, case=config.case)
    built = []
    for k in keys:
        progress(f"section {k!r} ...")
        sec = SECTIONS[k](ctx)
        if not isinstance(sec, Section):
            raise TypeError(f"section builder {k!r} returned {type(sec).__name__}")
        built.append((k, sec))
    progress(f"writing {out}/")
    alerts = [("Closed loop", a) for a in _loop_alerts(ctx.cache.get("frequency.margins"))]
    alerts += [(sec.title, a) for _, sec in built for a in sec.alerts]
    summary = {"config": config.to_dict(), "alerts": [f"{t}: {a}" for t, a in alerts]}
    for k, sec in built:
        summary[k] = sec.summary
    summary = json_safe(summary)
    # the folder is written whole: no stale figure of an earlier run, nothing half-written
    with atomic_dir(out, out_option, verb="report", force=force) as tmp:
        files, embedded = save_figures(built, tmp, dpi=dpi)
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n",
                                          encoding="utf-8")
        (tmp / "index.html").write_text(render_page(config, built, embedded, alerts),
                                        encoding="utf-8")
    figure_files = tuple(out / "figures" / f.name for f in files)
    return ReportResult(out_dir=out, index_html=out / "index.html",
                        summary_json=out / "summary.json", figure_files=figure_files,
                        sections=tuple(built), summary=summary)
