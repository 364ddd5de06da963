"""docs/results.md: the paper's experiments, one table each, from evaluation files.

``python -m rmpl.report results --out docs/results.md``. The rows, their commands and the globs of
their evaluation files are rows.yaml's; the prior measurements prior.yaml's. Per row and part (an
obstacle count of B, the seen shapes or the cylinder of C) the trials of every file the globs
match are pooled: a copy ``eval_NAME...json`` beside a checkpoint gives that checkpoint's trials
(its ``per_checkpoint`` entry, by the run directory), an ``eval.json`` all of its trials; one trial
per (run, scene, obstacle count). For success, near goal, failure and success + near goal: the
rate over the pooled trials with its Wilson 95% interval and its scene-clustered standard error
(:mod:`rmpl.report.stats`), and the mean +- sample std of the per-run rates. A row
without any file says "not run"; a row that prior.yaml's ``lost`` holds (measured under the
protocol before git kept run files) also shows those numbers, marked as such. Tables with parts get outcome bars (:mod:`rmpl.report.bars`)
of their measured rows, as img/results_TABLE.png beside the page (a table without parts with
``bars: true``); a table's ``curves`` (row ids)
get the rows' validation success over env steps and wall-clock (:func:`figures.learning_curves`),
as img/results_TABLE_curves.png.

Compute per row: the training runs its trials came from (the run directories of the
checkpoints), each run's CPU seconds and wall seconds from its ``finished`` record (the sum over
the loop's phases, rmpl/timing.py), summed over the row's runs, and the CPU models the records
name (:func:`rmpl.timing.host`; runs trained before it was recorded say "not recorded"). Then
the pretrained models the runs read (each run's ``pretrained.json``, rmpl/archive.py), once per
model however many runs share it, with the wall-clock its metrics.json records (collection and
fit; "not recorded" for a model fitted before it was, for the collection of data collected
before it was, and for image runs archived before their models were). Evaluation time is not
counted.
"""

from __future__ import annotations

import glob
import json
from dataclasses import dataclass
from pathlib import Path

import yaml

from rmpl.archive import DATA
from rmpl.report import bars, stats
from rmpl.report.confdoc import CONF, resolved_group
from rmpl.report.runs import Group, ReportError, load_run

HERE = Path(__file__).resolve().parent
ROWS, PRIOR = HERE / "rows.yaml", HERE / "prior.yaml"
COMMAND = "python -m rmpl.report results --out docs/results.md"
PART_HEAD = {"num_obstacles": "obstacles", "files": "shapes"}
OUTCOMES = {"success": ("success",), "near goal": ("near_goal",), "failure": ("failure",),
            "success + near goal": ("success", "near_goal")}  # fmt: skip
HEAD = (*OUTCOMES, "seeds", "trials")


@dataclass
class Stat:
    """One outcome's rate (a fraction) with what is known of it."""

    rate: float
    ci95: tuple[float, float] | None = None  # Wilson
    se: float | None = None  # scene-clustered
    seed_mean: float | None = None
    seed_std: float | None = None  # sample std over seeds; None: one seed or not known


@dataclass
class Cell:
    """One row's numbers on one part: a :class:`Stat` per known outcome of :data:`OUTCOMES`."""

    stats: dict[str, Stat]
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
    runs: dict[str, list[dict]] = {}
    for t in trials:
        runs.setdefault(t["_run"], []).append(t)
    scenes = [(t.get("scene_seed"), t.get("num_obstacles")) for t in trials]
    out = {}
    for name, kinds in OUTCOMES.items():
        pool = stats.pooled([float(t["outcome"] in kinds) for t in trials], scenes)
        m, s = stats.mean_std(
            [sum(t["outcome"] in kinds for t in r) / len(r) for r in runs.values()]
        )
        out[name] = Stat(pool.rate, pool.ci95, pool.se_scenes, m, s)
    sh = bars.shares(trials)
    fails = [sum(t["outcome"] == "failure" for t in r) / len(r) for r in runs.values()]
    sh["failure_std"] = stats.mean_std(fails)[1]
    return Cell(out, len(runs), len(trials), sh)


def from_numbers(d: dict) -> Cell:
    """A cell of the paper's or a prior measurement's numbers (%: ``success`` or ``per_seed``,
    ``std`` of success over seeds, ``near_goal``, ``failure``; ``seeds``, ``trials``)."""
    rate = {
        k: float(d[k]) / 100 for k in ("success", "near_goal", "failure") if d.get(k) is not None
    }
    seed_std, seeds = None, d.get("seeds")
    if d.get("per_seed"):
        rate["success"], seed_std = stats.mean_std([float(v) / 100 for v in d["per_seed"]])
        seeds = len(d["per_seed"])
    elif d.get("std") is not None:
        seed_std = float(d["std"]) / 100
    if "success" in rate and "near_goal" in rate:
        rate["success + near goal"] = rate["success"] + rate["near_goal"]
    trials, out = d.get("trials"), {}
    for name, key in zip(OUTCOMES, ("success", "near_goal", "failure", "success + near goal")):
        if key in rate:
            ci = stats.wilson(rate[key] * trials, trials) if trials else None
            sd = seed_std if key == "success" else None
            out[name] = Stat(rate[key], ci, None, rate[key] if sd is not None else None, sd)
    return Cell(out, seeds, trials)


LOST_KEYS = ("success", "near_goal", "failure", "success_near_goal")


def from_lost(d: dict) -> Cell:
    """A cell of a prior.yaml ``lost`` entry: per outcome [pooled rate, scene-clustered standard
    error, per-seed std] in %; with the same trials per seed the per-seed mean is the pooled rate,
    and the Wilson interval follows from it and ``trials``."""
    seeds, trials = int(d["seeds"]), int(d["trials"])
    out = {}
    for name, key in zip(OUTCOMES, LOST_KEYS):
        try:
            rate, se, std = d[key]
        except (KeyError, TypeError, ValueError):
            raise ReportError(f"prior.yaml: lost row {d.get('row')!r} needs {key}: [rate, se, std]") from None  # fmt: skip
        r = float(rate) / 100
        sd = None if std is None or seeds < 2 else float(std) / 100
        out[name] = Stat(r, stats.wilson(round(r * trials), trials), float(se) / 100, r if sd is not None else None, sd)  # fmt: skip
    return Cell(out, seeds, trials)


def lost_entry(lost: dict, table: dict, row: dict) -> dict | None:
    """The prior.yaml ``lost`` entry of ``row`` of ``table``, if any."""
    return next((d for d in lost.get("rows") or [] if d.get("table") == table["id"] and d.get("row") == row["id"]), None)  # fmt: skip


def _stat(s: Stat | None) -> str:
    """``pooled [Wilson] ±SE; mean ± std`` in %, the parts that are known."""
    if s is None:
        return "–"
    if s.ci95 is None and s.se is None and s.seed_std is not None:  # the paper's: mean ± std
        return f"{100 * s.seed_mean:.1f} ± {100 * s.seed_std:.1f}"
    text = f"{100 * s.rate:.1f}"
    if s.ci95 is not None:
        text += f" [{100 * s.ci95[0]:.1f}, {100 * s.ci95[1]:.1f}]"
    if s.se is not None:
        text += f" ±{100 * s.se:.1f}"
    if s.seed_std is not None:
        text += f"; {100 * s.seed_mean:.1f} ± {100 * s.seed_std:.1f}"
    return text


def cells(c: Cell | None, not_run: str = "not run") -> list[str]:
    if c is None:
        return [not_run] + [""] * (len(HEAD) - 1)
    return [_stat(c.stats.get(k)) for k in OUTCOMES] + [
        "–" if c.seeds is None else str(c.seeds),
        "–" if c.trials is None else str(c.trials),
    ]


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


def row_runs(row: dict, root: Path) -> list[Path]:
    """The training run directories whose checkpoints a row's trials came from, sorted."""
    files = row.get("files")
    pats = [p for v in files.values() for p in ([v] if isinstance(v, str) else v)] if isinstance(files, dict) else files  # fmt: skip
    out = set()
    for t in gather(pats, root) if pats else []:
        p = Path(t["_run"])
        p = p if p.is_dir() else p.parent
        if (p / "episodes.jsonl").exists():
            out.add(p)
    return sorted(out)


def compute(runs: list[Path]) -> str | None:
    """One line of the runs' training compute (module docstring); None for no run."""
    if not runs:
        return None
    cpu = wall = 0.0
    hosts, unfinished, unknown = set(), 0, 0
    for r in runs:
        try:
            fin = json.loads((r / "finished").read_text() or "{}")
        except (OSError, ValueError):
            unfinished += 1
            continue
        total = (fin.get("timing") or {}).get("total") or {}
        cpu += float(total.get("cpu_s", 0.0))
        wall += float(total.get("wall_s", 0.0))
        h = fin.get("host") or {}
        if h.get("cpu"):
            hosts.add(
                f"{h['cpu']} ({h.get('logical_cpus')} logical CPUs, {h.get('device', 'cpu')})"
            )
        else:
            unknown += 1
    done = len(runs) - unfinished
    where = sorted(hosts) + ([f"{unknown} run(s): CPU not recorded"] if unknown else [])
    line = (f"{done} run(s): {cpu / 3600:.1f} core-hours of CPU time, {wall / 3600:.1f} h wall-clock"
            f" in all; {'; '.join(where) or 'CPU not recorded'}")  # fmt: skip
    return line + (f"; {unfinished} run(s) not finished" if unfinished else "")


def pretraining(runs: list[Path], root: Path) -> str | None:
    """The pretrained models ``runs`` read and their recorded wall-clock (module docstring); None
    when no run reads one."""
    models, unnamed = {}, 0
    for r in runs:
        f = r / "pretrained.json"
        if f.is_file():
            models.update({v: k for k, v in json.loads(f.read_text()).items()})
            continue
        try:
            kind = (yaml.safe_load((r / "config.yaml").read_text()) or {})["obs"]["kind"]
        except (OSError, KeyError, TypeError, yaml.YAMLError):
            kind = None
        unnamed += kind == "vision"  # an image run archived before its models were
    parts = []
    for name, kind in sorted(models.items(), key=lambda m: (m[1] != "vae", m[0])):
        try:
            m = json.loads((root / "pretrain" / name / "metrics.json").read_text())
        except (OSError, ValueError):
            m = {}
        what = f"{'VAE' if kind == 'vae' else 'set CNN'} {Path(name).name}"
        if m.get("train_s") is None:
            parts.append(f"{what} (time not recorded)")
            continue
        if m.get("collect_s") is None:
            t = float(m["train_s"])
            parts.append(f"{what} fit {t / 60:.0f} min (its data's collection not recorded)")
            continue
        c, t = float(m["collect_s"]), float(m["train_s"])
        parts.append(f"{what} {(c + t) / 3600:.2f} h wall-clock (collection {c / 60:.0f} min, "
                     f"fit {t / 60:.0f} min)")  # fmt: skip
    if unnamed:
        parts.append(f"{unnamed} image run(s): models not recorded")
    return "pretraining, once for these runs: " + ", ".join(parts) if parts else None


def _lost_compute(lost: dict, table: dict, row: dict) -> str | None:
    gone = lost_entry(lost, table, row)
    if not gone or not gone.get("compute"):
        return None
    return f"at commit {lost['commit']} (files lost): {gone['compute']}"


def _title(by: str | None, part) -> str:
    if by is None:
        return "test scenes"
    return f"{part} obstacle" + "s" * (part != 1) if by == "num_obstacles" else str(part)


def _line(label: str, part, c: Cell | None, with_part: bool, not_run: str = "not run") -> str:
    lead = [label] + ([str(part)] if with_part else [])
    return "| " + " | ".join(lead + cells(c, not_run)) + " |"


def _prior_label(p: dict, default_perception: str | None, commit: str) -> str:
    bits = [f"`{p['old']}`"] + [p[k] for k in ("steps",) if p.get(k)]
    if p.get("perception") and p["perception"] != default_perception:
        bits.append(f"perception={p['perception']}")
    if p.get("note"):
        bits.append(p["note"])
    return f"↳ prior (commit {commit}, not under the protocol): " + ", ".join(bits)


def render_table(table: dict, root: Path, prior: dict, conf: Path, img: Path | None) -> list[str]:
    by, parts = _parts(table)
    lost = prior.get("lost") or {}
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
        gone = lost_entry(lost, table, row)
        if gone and with_part:
            raise ReportError(f"prior.yaml: lost row {row['id']!r}: only tables without parts")
        if any(c is not None for c in got.values()):
            out += [_line(label, p, c, with_part) for p, c in got.items()]
            name = row["label"].replace("`", "")
            measured[name] = {_title(by, p): c.shares for p, c in got.items() if c is not None}
        else:
            why = f"not run: {row['not_run']}" if row.get("not_run") else "not run"
            why = "files lost: measured at commit " + lost["commit"] + ", below" if gone else why
            out.append(_line(label, ", ".join(map(str, parts)), None, with_part, why))
        if gone:
            lab = f"↳ measured under the protocol at commit {lost['commit']}, files lost"
            out.append(_line(lab, None, from_lost(gone), with_part))
        for p in prior["rows"]:
            if p.get("table") == table["id"] and p.get("row") == row["id"]:
                lab = _prior_label(p, perception, prior["commit"])
                nums = p.get("parts") if with_part else {None: p}
                for part in [q for q in parts if q in (nums or {})]:
                    out.append(_line(lab, part, from_numbers({**p, **nums[part]}), with_part))
                    lab = "↳ prior, the same"
    if table.get("text"):  # rows.yaml's reading of the rows, kept beside them
        out += ["", " ".join(str(table["text"]).split())]
    out += ["", "Commands (each row's number in parentheses):", ""]
    for (train, evals), i in commands.items():
        steps = ([f"`{train}`"] if train else []) + [f"`{e}`" for e in evals]
        out.append(f"{i}. " + ", then ".join(steps))
    runs = {r["id"]: row_runs(r, root) for r in table["rows"] if r.get("files")}
    lines = [(r, compute(runs[r["id"]]), pretraining(runs[r["id"]], root)) for r in table["rows"] if r["id"] in runs]  # fmt: skip
    lines = [(r, "; ".join(filter(None, [c, p])) or None) for r, c, p in lines]
    lines = [(r, c or _lost_compute(lost, table, r)) for r, c in lines]
    if any(c for _, c in lines):
        out += ["", "Compute per row (training: each run's `finished` record; pretraining: the models' metrics.json, once per model; evaluations not counted):", ""]  # fmt: skip
        out += [f"- {r['label']}: {c}" for r, c in lines if c]
    curves = [r for r in table["rows"] if r["id"] in (table.get("curves") or []) and runs.get(r["id"])]  # fmt: skip
    if img is not None and curves:
        from rmpl.report import figures  # matplotlib: only where a figure is drawn

        name = f"results_{table['id']}_curves"
        groups = [Group(r["id"], r["label"].replace("`", ""), [load_run(p) for p in runs[r["id"]]]) for r in curves]  # fmt: skip
        figures.learning_curves(groups, img / name, f"{table['title']}: validation success while training")  # fmt: skip
        out += ["", f"![{table['title']}: learning curves](img/{name}.png)"]
    if img is not None and measured and (with_part or table.get("bars")):
        name = f"results_{table['id']}"
        bars.figure(measured, img / name, table["title"])
        out += ["", f"![{table['title']}](img/{name}.png)"]
    return out


def render(root: Path = DATA, rows: Path = ROWS, prior: Path = PRIOR, conf: Path = CONF,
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
        "Success, near goal and failure are the paper's outcomes (docs/env.md); success + near goal",
        "compares with the paper's bars. Each cell, in %: the rate pooled over every trial of the",
        "row [its Wilson 95% interval] ±its scene-clustered standard error; the per-seed mean ±",
        "sample std (rmpl/report/stats.py). Parts not known are left out; – : not known.",
        "Rows marked prior come from rmpl/report/prior.yaml: numbers of commit 8aa7a3b, measured",
        "before the protocol on other scenes; that commit's docs/results.md is the research log.",
    ]
    if (old.get("lost") or {}).get("rows"):
        out += [
            f'Rows marked "measured under the protocol at commit {old["lost"]["commit"]}, files lost" were',
            "measured under the protocol before git kept run files (docs/data/README.md); their numbers",
            "are that commit's page's, and the row's command makes the files again.",
        ]
    for t in tables:
        out += render_table(t, Path(root), old, conf, img)
    return "\n".join(out) + "\n"


BEGIN = "<!-- python -m rmpl.report results writes table {id} here; do not edit -->"
END = "<!-- end of table {id} -->"


def _mean_std(st: Stat) -> str:
    if st.seed_std is None:
        return f"{100 * st.rate:.0f}"
    return f"{100 * st.seed_mean:.0f} ± {100 * st.seed_std:.0f}"


def compact(table: dict, root: Path, lost: dict | None = None) -> list[str]:
    """A short table of a table without parts, for another page: per row the seeds, success and
    success + near goal (the per-seed mean ± std), the pooled share of trials that collided,
    and the best periodic validation success (the mean over the row's runs); a row in ``lost``
    (prior.yaml) also gets the numbers measured at its commit, marked as such."""
    lost = lost or {}
    out = ["| configuration | seeds | test success % | success + near goal % | collided % | best validation % |",
           "|---|---|---|---|---|---|"]  # fmt: skip
    for row in (r for r in table["rows"] if r.get("files")):
        c = row_cells(row, None, [None], root)[None]
        label = row["label"]
        gone = lost_entry(lost, table, row)
        if gone:
            g = from_lost(gone)
            where = f"at commit {lost['commit']}, files lost"
            lead = f"| {label} | {g.seeds}, {where}" if c is None else f"| ↳ {where} | {g.seeds}"
            tail = f"{_mean_std(g.stats['success'])} | {_mean_std(g.stats['success + near goal'])} | {gone['collided']:.0f} | {gone['best_validation']:.0f} |"  # fmt: skip
            lost_line = f"{lead} | {tail}"
        if c is None:
            out.append(lost_line if gone else f"| {label} | not run | | | | |")
            continue
        best = [max(e["success_rate"] for e in run.evals)
                for run in map(load_run, row_runs(row, root)) if run.evals]  # fmt: skip
        val = f"{100 * sum(best) / len(best):.0f}" if best else "–"
        out.append(
            f"| {label} | {c.seeds} | {_mean_std(c.stats['success'])} | "
            f"{_mean_std(c.stats['success + near goal'])} | "
            f"{100 * c.shares['failure_collision']:.0f} | {val} |"
        )
        if gone:
            out.append(lost_line)
    return out


def embed(doc: Path, root: Path = DATA, rows: Path = ROWS, prior: Path | None = PRIOR) -> bool:
    """Rewrite, in ``doc``, each block between :data:`BEGIN` and :data:`END` of a table id with
    :func:`compact` of that table; True when ``doc`` changed."""
    text = Path(doc).read_text()
    lost = (yaml.safe_load(Path(prior).read_text()) or {}).get("lost") if prior else None
    new = text
    for t in yaml.safe_load(Path(rows).read_text()).get("tables") or []:
        b, e = BEGIN.format(id=t["id"]), END.format(id=t["id"])
        if b in new:
            if e not in new[new.index(b) :]:
                raise ReportError(f"{doc}: {b!r} without {e!r}")
            head, rest = new.split(b, 1)
            new = "\n".join([head + b, *compact(t, Path(root), lost), e + rest.split(e, 1)[1]])
    if new != text:
        Path(doc).write_text(new)
    return new != text


def write(out: Path, root: Path = DATA, embed_in: tuple[Path, ...] = (), **kw) -> str:
    """The page into ``out``, its figures into img/ beside it, and the compact tables into the
    marked blocks of ``embed_in`` (:func:`embed`)."""
    out = Path(out)
    text = render(root, img=out.parent / "img", **kw)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    for doc in embed_in:
        embed(doc, root, kw.get("rows", ROWS), kw.get("prior", PRIOR))
    return text
