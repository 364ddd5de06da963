"""docs/results.md (python -m rmpl.report results) from eval.json files in the schema rmpl.eval
writes (a pooled file copied beside every checkpoint it evaluated): a row filled from its files
with hand-computed statistics, a row without files "not run", the figure, bad input."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from rmpl.report import results
from rmpl.report.cli import main

ROOT = Path(__file__).resolve().parent.parent
Z = 1.959963984540054


# --------------------------------------------------------------------------- eval.json files
def _trial(seed, count, outcome, group):
    return {"scene_seed": seed, "num_obstacles": count, "outcome": outcome, "group": group,
            "collided": outcome == "failure", "final_dist": 0.01, "return": 1.0}  # fmt: skip


def _eval_doc(experiment, runs: dict[str, dict], counts=(None,)):
    """An eval.json as rmpl.eval writes it: every checkpoint in ``runs`` (checkpoint path ->
    {count: [outcome per scene]}) pooled into one file."""
    per_checkpoint, per_trial = [], []
    for ckpt, by_count in runs.items():
        for n in counts:
            label = f"learned seed={ckpt}" + (f" n={n}" if n is not None else "")
            outs = by_count[n]
            per_checkpoint.append({"checkpoint": ckpt, "train_seed": 0, "num_obstacles": n,
                                   "cell": None, "label": label, "summary": {}})  # fmt: skip
            per_trial += [_trial(9_000_000 + i, n, o, label) for i, o in enumerate(outs)]
    rate = {k: sum(t["outcome"] == k for t in per_trial) / len(per_trial)
            for k in ("success", "near_goal", "failure")}  # fmt: skip
    doc = {"experiment": experiment, "policy": "learned", "eval_seed": 9_000_000,
           "trials": len(per_trial), "success_rate": rate["success"],
           "near_goal_rate": rate["near_goal"], "failure_rate": rate["failure"],
           "collision_rate": rate["failure"], "success_ci95": None,
           "per_checkpoint": per_checkpoint, "per_trial": per_trial, "settings": "eval.scenes=test"}  # fmt: skip
    if counts != (None,):
        doc["by_count"] = {
            str(n): {"trials": sum(t["num_obstacles"] == n for t in per_trial)} for n in counts
        }
    return doc


S, N, F = "success", "near_goal", "failure"
# two recommended seeds and one recipe=paper seed of B, four scenes per count
B_RUNS = {
    "recommended": {0: {1: [S, S, F, S], 2: [S, N, S, S], 3: [S, S, S, F]},
                    1: {1: [S, S, S, S], 2: [F, N, S, S], 3: [S, F, S, F]}},
    "recipe_paper": {0: {1: [F] * 4, 2: [F] * 4, 3: [N, F, F, F]}},
}  # fmt: skip


def _files(table: str, row: str) -> str:
    spec = yaml.safe_load(results.ROWS.read_text())
    t = next(t for t in spec["tables"] if t["id"] == table)
    return next(r for r in t["rows"] if r["id"] == row)["files"]


@pytest.fixture
def tree(tmp_path):
    """docs/data/ as the protocol's evaluations leave it (where rows.yaml looks) for B's
    recommended and recipe=paper rows, and A's zero floor."""
    runs = {}  # checkpoint -> outcomes, and the copy each checkpoint gets
    for row, seeds in B_RUNS.items():
        for seed, outcomes in seeds.items():
            copy = tmp_path / _files("B", row).replace("seed=*", f"seed={seed}")
            runs[str((copy.parent / "checkpoint.pt").relative_to(tmp_path))] = (outcomes, copy)
    doc = _eval_doc("generalize_counts", {k: v[0] for k, v in runs.items()}, counts=(1, 2, 3))
    for _, copy in runs.values():  # the same pooled file beside every checkpoint it evaluated
        copy.parent.mkdir(parents=True)
        copy.write_text(json.dumps(doc))
        (copy.parent / "eval_generalize_counts.json").write_text("{}")  # validation: no row's
    zero = tmp_path / _files("A", "floor_zero")
    zero.parent.mkdir(parents=True)
    zero.write_text(json.dumps(_eval_doc("rpl_single", {None: {None: [S, F, F, F, F]}})))
    return tmp_path


def _row(text: str, label: str, part=None) -> list[str]:
    """The cells of the line of row ``label`` (its command number left out) and ``part``."""
    for x in text.splitlines():
        cells = [c.strip() for c in x.strip("|").split("|")]
        if re.fullmatch(re.escape(label) + r" \(\d+\)", cells[0]) and (
            part is None or cells[1] == str(part)
        ):
            return cells
    raise AssertionError(f"no line of {label!r} {part}")


def test_a_row_is_filled_from_its_files_with_hand_computed_statistics(tree):
    text = results.render(tree)
    # recommended B, 1 obstacle: seed 0 [S S F S], seed 1 [S S S S] on the same 4 scenes
    cells = _row(text, "recommended", 1)
    p, n = 7 / 8, 8
    den = 1 + Z * Z / n
    mid, half = p + Z * Z / (2 * n), Z * math.sqrt(p * (1 - p) / n + Z * Z / (4 * n * n))
    lo, hi = 100 * (mid - half) / den, 100 * (mid + half) / den
    m = np.array([1, 1, 0.5, 1])  # the scene means over the two seeds
    se = 100 * math.sqrt(((m - p) ** 2).sum() / (4 * 3))
    sd = 100 * math.sqrt(((0.75 - p) ** 2 + (1.0 - p) ** 2) / 1)  # per seed 75% and 100%
    assert cells[2] == f"87.5 [{lo:.1f}, {hi:.1f}] ±{se:.1f}; 87.5 ± {sd:.1f}"
    assert cells[3].startswith("0.0 [0.0, ") and cells[3].endswith("±0.0; 0.0 ± 0.0")
    assert cells[4].startswith("12.5 [") and cells[4].endswith(f"±{se:.1f}; 12.5 ± {sd:.1f}")
    assert cells[5] == cells[2]  # no near-goal stop on 1 obstacle
    assert cells[6:] == ["2", "8"]
    # 2 obstacles: near-goal stops count in success + near goal
    rates = [c.split(" ")[0] for c in _row(text, "recommended", 2)[2:6]]
    assert rates == ["62.5", "25.0", "12.5", "87.5"]
    # recipe=paper: only its own checkpoint's trials, though the file pools all three
    cells = _row(text, "`recipe=paper`", 3)
    assert [c.split(" ")[0] for c in cells[2:5]] == ["0.0", "25.0", "75.0"]
    assert "; " not in cells[2] and cells[6:] == ["1", "4"]  # one seed: no std
    assert _row(text, "`obs=state`", "1, 2, 3")[2] == "not run"  # no file: not run
    zero = _row(text, "floor: zero residual (RMPflow alone)")
    assert [c.split(" ")[0] for c in zero[1:4]] == ["20.0", "0.0", "80.0"]
    assert _row(text, "recommended, RPL")[1] == "not run"
    # each row's commands, and the prior numbers marked as such
    ref = _row(text, "recommended", 1)[0].rsplit("(", 1)[1].rstrip(")")
    train = "`python -m rmpl.train experiment=rpl_multi seed=0..4`"
    assert f"{ref}. {train}, then `python -m rmpl.eval experiment=generalize_counts eval" in text
    assert (
        "↳ prior (commit 8aa7a3b, not under the protocol): `rpl_multi_readout_truth_clearance"
        in text
    )
    assert text.startswith(
        "# Results\n\nGenerated by `python -m rmpl.report results --out docs/results.md`"
    )
    assert "docs/protocol.md" in text


def test_the_cli_writes_the_page_and_the_outcome_bars(tree, capsys):
    out = tree / "docs" / "results.md"
    assert main(["results", "--out", str(out), "--data", str(tree)]) == 0
    rows = lambda t: [x for x in t.splitlines() if x.startswith("|")]  # noqa: E731
    assert rows(out.read_text()) == rows(results.render(tree))
    png = tree / "docs" / "img" / "results_B.png"  # B has measured rows; C has none
    assert (
        png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "](img/results_B.png)" in out.read_text()
    )
    assert not (tree / "docs" / "img" / "results_C.png").exists()
    assert "wrote" in capsys.readouterr().out


def test_a_broken_eval_file_is_one_line_and_exit_2(tree, capsys):
    bad = tree / _files("B", "recommended").replace("seed=*", "seed=0")
    bad.write_text("{not json")
    with pytest.raises(SystemExit) as e:
        main(["results", "--out", str(tree / "r.md"), "--data", str(tree)])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and err.startswith("error:") and str(bad) in err and "\n" not in err


def test_the_committed_page_holds_every_table_and_fits():
    text = (ROOT / "docs" / "results.md").read_text()
    for t in ("## A:", "## B:", "## C:"):
        assert t in text
    assert len(text.splitlines()) <= 250


def test_a_row_can_say_why_it_was_not_run(tmp_path):
    row = {"id": "r", "label": "r", "eval": "python -m rmpl.eval experiment=rpl_single",
           "files": "sweeps/none/*.json", "not_run": "the paper's method did not learn A"}  # fmt: skip
    rows = tmp_path / "rows.yaml"
    rows.write_text(yaml.safe_dump({"tables": [{"id": "X", "title": "X", "rows": [row]}]}))
    text = results.render(tmp_path, rows=rows)
    assert "| r (1) | not run: the paper's method did not learn A |" in text


def test_a_tables_text_follows_its_rows_as_one_paragraph(tmp_path):
    row = {"id": "r", "label": "r", "eval": "python -m rmpl.eval", "files": "none/*.json"}
    spec = {"id": "X", "title": "X", "rows": [row], "text": "The rows say\n  one thing."}
    rows = tmp_path / "rows.yaml"
    rows.write_text(yaml.safe_dump({"tables": [spec]}))
    text = results.render(tmp_path, rows=rows)
    assert "| r (1) | not run |" in text
    assert text.index("The rows say one thing.") > text.index("| r (1)")
    assert text.index("The rows say one thing.") < text.index("Commands")


def test_a_compact_table_is_written_into_the_marked_block_of_another_page(tree):
    spec = yaml.safe_load(results.ROWS.read_text())
    a = next(t for t in spec["tables"] if t["id"] == "A")
    rows = tree / "rows.yaml"
    rows.write_text(yaml.safe_dump({"tables": [a]}))
    doc = tree / "method.md"
    b, e = results.BEGIN.format(id="A"), results.END.format(id="A")
    doc.write_text(f"# Method\n\nbefore\n\n{b}\nold table\n{e}\n\nafter\n")
    assert results.embed(doc, tree, rows) and not results.embed(doc, tree, rows)  # idempotent
    text = doc.read_text()
    assert "old table" not in text and text.startswith("# Method\n\nbefore\n\n" + b + "\n")
    assert text.endswith(e + "\n\nafter\n")
    zero = next(x for x in text.splitlines() if x.startswith("| floor: zero residual"))
    assert (
        zero == "| floor: zero residual (RMPflow alone) | 1 | 20 | 20 | 80 | – |"
    )  # [S F F F F], failures collide
    assert "| recommended, RPL | not run | | | | |" in text
    doc.write_text(f"{b}\nno end marker\n")
    with pytest.raises(results.ReportError):
        results.embed(doc, tree, rows)


def test_a_row_measured_before_git_kept_its_files_shows_that_commits_numbers_marked(tmp_path):
    rows = [{"id": r, "label": r, "eval": "python -m rmpl.eval", "files": f"runs/{r}/eval_x.json"}
            for r in ("gone", "back")]  # fmt: skip
    spec = tmp_path / "rows.yaml"
    spec.write_text(yaml.safe_dump({"tables": [{"id": "X", "title": "X", "rows": rows}]}))
    nums = {"seeds": 3, "trials": 300, "success": [31.3, 2.7, 10.6], "near_goal": [10.3, 1.6, 5.9],
            "failure": [58.3, 2.9, 5.0], "success_near_goal": [41.7, 2.9, 5.0], "collided": 45,
            "best_validation": 45, "compute": "3 run(s): 2.5 core-hours"}  # fmt: skip
    lost = [{"table": "X", "row": r, **nums} for r in ("gone", "back")]
    prior = tmp_path / "prior.yaml"
    prior.write_text(yaml.safe_dump({"commit": "c0", "rows": [], "lost": {"commit": "abc123", "rows": lost}}))  # fmt: skip
    back = tmp_path / "runs" / "back" / "eval_x.json"  # the rerun of "back": one seed, 2 of 4
    back.parent.mkdir(parents=True)
    back.write_text(json.dumps(_eval_doc("rpl_single", {None: {None: [S, S, F, F]}})))
    text = results.render(tmp_path, rows=spec, prior=prior)
    lines = text.splitlines()
    assert "| gone (1) | files lost: measured at commit abc123, below |" in text
    k = 94  # 31.3% of 300 trials
    lo, hi = (100 * v for v in results.stats.wilson(k, 300))
    mark = "| ↳ measured under the protocol at commit abc123, files lost | "
    want = f"{mark}31.3 [{lo:.1f}, {hi:.1f}] ±2.7; 31.3 ± 10.6 | "
    assert lines[lines.index(next(x for x in lines if x.startswith("| gone (1)"))) + 1].startswith(want)  # fmt: skip
    i = lines.index(next(x for x in lines if x.startswith("| back (1)")))
    assert lines[i].split(" | ")[1].startswith("50.0 [") and lines[i + 1].startswith(want)
    assert "- gone: at commit abc123 (files lost): 3 run(s): 2.5 core-hours" in text
    assert "measured under the protocol before git kept run files" in text
    # the compact table: the lost numbers in the row, or under the rerun's line
    short = results.compact(yaml.safe_load(spec.read_text())["tables"][0], tmp_path,
                            yaml.safe_load(prior.read_text())["lost"])  # fmt: skip
    assert "| gone | 3, at commit abc123, files lost | 31 ± 11 | 42 ± 5 | 45 | 45 |" in short
    j = next(n for n, x in enumerate(short) if x.startswith("| back | 1 | 50 | 50 |"))
    assert short[j + 1] == "| ↳ at commit abc123, files lost | 3 | 31 ± 11 | 42 ± 5 | 45 | 45 |"
    # a lost entry without its numbers is one clear error
    prior.write_text(yaml.safe_dump({"commit": "c0", "rows": [], "lost": {"commit": "abc123", "rows": [{"table": "X", "row": "gone", "seeds": 1, "trials": 1}]}}))  # fmt: skip
    with pytest.raises(results.ReportError, match="needs success"):
        results.render(tmp_path, rows=spec, prior=prior)
