"""``python -m rmpl.report``: figures and tables from runs and evaluations.

Three commands::

    python -m rmpl.report DIR [DIR ...] [--out OUT]     figures + report.md of training runs
    python -m rmpl.report results --out docs/results.md  the results page (rows.yaml, prior.yaml)
    python -m rmpl.report config --out docs/configuration.md   every config group and key

Modules: :mod:`~rmpl.report.runs` (loading runs, curves across seeds),
:mod:`~rmpl.report.figures` and :mod:`~rmpl.report.summary` (a training report),
:mod:`~rmpl.report.stats` (pooled rates, Wilson interval, scene-clustered standard error),
:mod:`~rmpl.report.bars` (outcome bars), :mod:`~rmpl.report.results` (the results page),
:mod:`~rmpl.report.confdoc` (docs/configuration.md), :mod:`~rmpl.report.cli`.
"""

from rmpl.report.cli import main
from rmpl.report.figures import FIGURES, TERMS
from rmpl.report.runs import (
    GRID,
    WINDOW,
    Group,
    ReportError,
    Run,
    align,
    clip_run,
    find_runs,
    group_runs,
    load_run,
    mean_std,
    read_heldout,
    read_jsonl,
    running_mean,
    variant_of,
)
from rmpl.report.summary import (
    failure_modes,
    first_reach,
    group_summary,
    heldout_rows,
    make_report,
    markdown_table,
    sample_efficiency,
    scene_agreement,
    timing_rows,
)

__all__ = [
    "FIGURES", "GRID", "TERMS", "WINDOW", "Group", "ReportError", "Run", "align", "clip_run",
    "failure_modes", "find_runs", "first_reach", "group_runs", "group_summary", "heldout_rows",
    "load_run", "main", "make_report", "markdown_table", "mean_std", "read_heldout", "read_jsonl",
    "running_mean", "sample_efficiency", "scene_agreement", "timing_rows", "variant_of",
]  # fmt: skip
