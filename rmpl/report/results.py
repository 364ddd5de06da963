"""docs/results.md: the paper's experiments, one table each, from evaluation files.

``python -m rmpl.report results --out docs/results.md``. The rows, their commands and the globs of
their evaluation files are rows.yaml's; the prior measurements prior.yaml's. Per row and part (an
obstacle count of B, the seen shapes or the cylinder of C) the trials of every file the globs
match are pooled: a copy ``eval_NAME...json`` beside a checkpoint gives that checkpoint's trials
(its ``per_checkpoint`` entry, by the run directory), an ``eval.json`` all of its trials; one trial
per (run, scene, obstacle count). Success, near goal and failure are the shares of the pooled
trials; the per-seed success is the mean +- sample std over runs; the pooled success has its
Wilson 95% interval and its scene-clustered standard error (:mod:`rmpl.report.stats`). A row
without any file says "not run". Tables with parts get outcome bars (:mod:`rmpl.report.bars`)
of their measured rows, as img/results_TABLE.png beside the page.
"""

from __future__ import annotations

import glob
import json
from dataclasses import dataclass
from pathlib import Path

import yaml

from rmpl.report import bars, stats
from rmpl.report.confdoc import CONF, resolved_group
from rmpl.report.runs import ReportError

HERE = Path(__file__).resolve().parent
ROWS, PRIOR = HERE / "rows.yaml", HERE / "prior.yaml"
COMMAND = "python -m rmpl.report results --out docs/results.md"
PART_HEAD = {"num_obstacles": "obstacles", "files": "shapes"}
HEAD = ("success", "near goal", "failure", "success + near goal", "success per seed",
        "pooled success [Wilson 95%]", "scene SE", "seeds", "trials")  # fmt: skip


@dataclass
class Cell:
    """One row's numbers on one part (rates as fractions; None: not known)."""

    success: float | None = None
    near_goal: float | None = None
    failure: float | None = None
    per_seed: tuple[float, float | None] | None = None  # mean, sample std
    pooled: stats.Pooled | None = None
    ci95: tuple[float, float] | None = None
    seeds: int | None = None
    trials: int | None = None
    shares: dict | None = None  # outcome bars: bars.shares + failure_std


def file_trials(path: Path) -> list[dict]:
    """The trials ``path`` holds for its row, each with ``_run`` (the run it evaluated)."""
    try:
        data = json.loads(path.read_text())
        trials = list(data["per_trial"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ReportError(f"{path}: not an rmpl.eval result with per_trial ({e})") from None
    ckpt = {c.get("label"): c.get("checkpoint") for c in data.get("per_checkpoint") or []}
    if path.name.startswith("eval_"):  # a copy beside a checkpoint: that checkpoint's trials
        mine = {lab for lab, c in ckpt.items() if c and Path(c).parent.parts[-2:] == path.parent.parts[-2:]}  # fmt: skip
        if mine:
            trials = [t for t in trials if t.get("group") in mine]
        elif len(set(ckpt.values())) > 1:
            raise ReportError(f"{path}: none of its checkpoints is in {path.parent}")
        return [{**t, "_run": str(path.parent)} for t in trials]
    return [{**t, "_run": ckpt.get(t.get("group")) or str(path)} for t in trials]


def gather(patterns, root: Path) -> list[dict]:
    """The trials of every file the globs ``patterns`` match under ``root``, one per
    (run, scene, obstacle count)."""
    if isinstance(patterns, str):
        patterns = [patterns]
    seen, out = set(), []
    for pat in patterns or []:
        for f in sorted(glob.glob(str(root / pat))):
            for t in file_trials(Path(f)):
                key = (t["_run"], t.get("scene_seed"), t.get("num_obstacles"))
                if key not in seen:
                    seen.add(key)
                    out.append(t)
    return out


def measure(trials: list[dict]) -> Cell | None:
    """The statistics of pooled trials (module docstring); None for no trial."""
    if not trials:
        return None
    n = len(trials)
    rate = {
        k: sum(t["outcome"] == k for t in trials) / n for k in ("success", "near_goal", "failure")
    }
    runs: dict[str, list[dict]] = {}
    for t in trials:
        runs.setdefault(t["_run"], []).append(t)
    per_run = [sum(t["outcome"] == "success" for t in r) / len(r) for r in runs.values()]
    hits = [float(t["outcome"] == "success") for t in trials]
    pool = stats.pooled(hits, [(t.get("scene_seed"), t.get("num_obstacles")) for t in trials])
    sh = bars.shares(trials)
    fails = [sum(t["outcome"] == "failure" for t in r) / len(r) for r in runs.values()]
    sh["failure_std"] = stats.mean_std(fails)[1]
    return Cell(rate["success"], rate["near_goal"], rate["failure"], stats.mean_std(per_run),
                pool, pool.ci95, len(runs), n, sh)  # fmt: skip


def from_numbers(d: dict) -> Cell:
    """A cell of the paper's or a prior measurement's numbers (%: success or per_seed, std,
    near_goal, failure, seeds, trials)."""
    pct = lambda k: None if d.get(k) is None else float(d[k]) / 100  # noqa: E731
    per_seed = None
    if d.get("per_seed"):
        m, s = stats.mean_std([float(v) / 100 for v in d["per_seed"]])
        per_seed, success, seeds = (m, s), m, len(d["per_seed"])
    else:
        success, seeds = pct("success"), d.get("seeds")
        if d.get("std") is not None:
            per_seed = (success, pct("std"))
    trials = d.get("trials")
    ci = stats.wilson(success * trials, trials) if success is not None and trials else None
    return Cell(success, pct("near_goal"), pct("failure"), per_seed, None, ci, seeds, trials)


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}%"


def cells(c: Cell | None) -> list[str]:
    if c is None:
        return ["not run"] + [""] * (len(HEAD) - 1)
    both = None if c.success is None or c.near_goal is None else c.success + c.near_goal
    seed = "–"
    if c.per_seed is not None:
        m, s = c.per_seed
        seed = f"{100 * m:.1f}%" if s is None else f"{100 * m:.1f} ± {100 * s:.1f}%"
    pooled = "–"
    if c.success is not None and c.ci95 is not None:
        pooled = f"{_pct(c.success)} [{100 * c.ci95[0]:.1f}, {100 * c.ci95[1]:.1f}]"
    se = (
        "–" if c.pooled is None or c.pooled.se_scenes is None else f"{100 * c.pooled.se_scenes:.1f}"
    )
    return [_pct(c.success), _pct(c.near_goal), _pct(c.failure), _pct(both), seed, pooled, se,
            "–" if c.seeds is None else str(c.seeds), "–" if c.trials is None else str(c.trials)]  # fmt: skip


def _parts(table: dict) -> tuple[str | None, list]:
    p = table.get("parts") or {}
    return p.get("by"), list(p.get("values") or [None])


def row_cells(row: dict, by: str | None, parts: list, root: Path) -> dict:
    """``{part: Cell | None}`` of a measured row."""
    files = row.get("files")
    if by == "files":
        if not isinstance(files, dict):
            raise ReportError(f"rows.yaml: row {row['id']!r} needs files per part {parts}")
        return {p: measure(gather(files.get(p), root)) for p in parts}
    trials = gather(files, root)
    if by is None:
        return {None: measure(trials)}
    return {p: measure([t for t in trials if t.get(by) == p]) for p in parts}


def _title(by: str | None, part) -> str:
    return f"{part} obstacle" + "s" * (part != 1) if by == "num_obstacles" else str(part)


def _line(label: str, part, c: Cell | None, with_part: bool) -> str:
    lead = [label] + ([str(part)] if with_part else [])
    return "| " + " | ".join(lead + cells(c)) + " |"


def _prior_label(p: dict, default_perception: str | None, commit: str) -> str:
    bits = [f"`{p['old']}`"] + [p[k] for k in ("steps",) if p.get(k)]
    if p.get("perception") and p["perception"] != default_perception:
        bits.append(f"perception={p['perception']}")
    if p.get("note"):
        bits.append(p["note"])
    return f"↳ prior (commit {commit}, not under the protocol): " + ", ".join(bits)


def render_table(table: dict, root: Path, prior: dict, conf: Path, img: Path | None) -> list[str]:
    by, parts = _parts(table)
    with_part = by is not None
    perception = resolved_group("perception", table.get("experiment"), conf)
    out = ["", f"## {table['title']}", ""]
    head = ["row"] + ([PART_HEAD.get(by, by)] if with_part else []) + list(HEAD)
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    commands: dict[tuple, int] = {}
    measured: dict[str, dict] = {}
    for row in table["rows"]:
        label = row["label"]
        if row.get("paper"):
            nums = row["paper"] if with_part else {None: row["paper"]}
            out += [_line(label, p, from_numbers(nums[p]), with_part) for p in parts if p in nums]
            continue
        evals = row.get("eval") or []
        key = (row.get("train"), tuple([evals] if isinstance(evals, str) else evals))
        ref = commands.setdefault(key, len(commands) + 1)
        label = f"{label} ({ref})"
        got = row_cells(row, by, parts, root)
        if any(c is not None for c in got.values()):
            out += [_line(label, p, c, with_part) for p, c in got.items()]
            name = row["label"].replace("`", "")
            measured[name] = {_title(by, p): c.shares for p, c in got.items() if c is not None}
        else:
            out.append(_line(label, ", ".join(map(str, parts)), None, with_part))
        for p in prior["rows"]:
            if p.get("table") == table["id"] and p.get("row") == row["id"]:
                lab = _prior_label(p, perception, prior["commit"])
                nums = p.get("parts") if with_part else {None: p}
                for part in [q for q in parts if q in (nums or {})]:
                    out.append(_line(lab, part, from_numbers({**p, **nums[part]}), with_part))
                    lab = "↳ prior, the same"
    out += ["", "Commands (each row's number in parentheses):", ""]
    for (train, evals), i in commands.items():
        steps = ([f"`{train}`"] if train else []) + [f"`{e}`" for e in evals]
        out.append(f"{i}. " + ", then ".join(steps))
    if img is not None and measured and with_part:
        name = f"results_{table['id']}"
        bars.figure(measured, img / name, table["title"])
        out += ["", f"![{table['title']}](img/{name}.png)"]
    return out


def render(root: Path = Path("."), rows: Path = ROWS, prior: Path = PRIOR, conf: Path = CONF,
           img: Path | None = None) -> str:  # fmt: skip
    """The page (module docstring); ``img``: where the figures go (None: none drawn)."""
    try:
        spec = yaml.safe_load(Path(rows).read_text())
        old = yaml.safe_load(Path(prior).read_text()) if prior else {"rows": [], "commit": ""}
    except (OSError, yaml.YAMLError) as e:
        raise ReportError(f"{e}") from None
    tables = spec.get("tables") or []
    perc = {t["id"]: resolved_group("perception", t.get("experiment"), conf) for t in tables}
    recipe = resolved_group("recipe", None, conf)
    what = ", ".join(f"{k} `perception={v}`" for k, v in perc.items())
    if len(set(perc.values())) == 1:
        what = f"`perception={next(iter(perc.values()))}`"
    out = [
        "# Results",
        "",
        f"Generated by `{COMMAND}` from the evaluation files",
        "that rmpl/report/rows.yaml names; do not edit. The runs and evaluations follow",
        f"docs/protocol.md. Recommended = the defaults: `recipe={recipe}`, {what}.",
        "Success, near goal and failure are the paper's outcomes",
        "(docs/env.md) over every trial of the row; success + near goal compares with the paper's",
        "bars; the per-seed success is the mean ± sample std over seeds; the pooled success has its",
        "Wilson 95% interval and its scene-clustered standard error in points (rmpl/report/stats.py).",
        "Rows marked prior come from rmpl/report/prior.yaml: numbers of commit 8aa7a3b, measured",
        "before the protocol on other scenes; that commit's docs/results.md is the research log.",
    ]
    for t in tables:
        out += render_table(t, Path(root), old, conf, img)
    return "\n".join(out) + "\n"


def write(out: Path, root: Path = Path("."), **kw) -> str:
    out = Path(out)
    text = render(root, img=out.parent / "img", **kw)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text
