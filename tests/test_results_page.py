"""docs/results.md (python -m rmpl.report results) from eval.json files in the schema rmpl.eval
writes (a pooled file copied beside every checkpoint it evaluated): a row filled from its files
with hand-computed statistics, a row without files "not run", the figure, bad input."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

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
    "sweeps/rpl_multi/seed=0/checkpoint.pt": {1: [S, S, F, S], 2: [S, N, S, S], 3: [S, S, S, F]},
    "sweeps/rpl_multi/seed=1/checkpoint.pt": {1: [S, S, S, S], 2: [F, N, S, S], 3: [S, F, S, F]},
    "sweeps/rpl_multi/recipe=paper,seed=0/checkpoint.pt": {1: [F] * 4, 2: [F] * 4, 3: [N, F, F, F]},
}


@pytest.fixture
def tree(tmp_path):
    """sweeps/ and outputs/ as the protocol's commands leave them for B, and A's zero floor."""
    doc = _eval_doc("generalize_counts", B_RUNS, counts=(1, 2, 3))
    for ckpt in B_RUNS:  # the same pooled file beside every checkpoint it evaluated
        d = tmp_path / Path(ckpt).parent
        d.mkdir(parents=True)
        (d / "eval_generalize_counts,eval.scenes=test.json").write_text(json.dumps(doc))
        (d / "eval_generalize_counts.json").write_text("{}")  # a validation copy: not a row's
    zero = _eval_doc("rpl_single", {None: {None: [S, F, F, F, F]}})
    out = tmp_path / "outputs/eval/rpl_single/eval.scenes=test,policy=zero"
    out.mkdir(parents=True)
    (out / "eval.json").write_text(json.dumps(zero))
    return tmp_path


def _row(text: str, start: str) -> list[str]:
    line = next(x for x in text.splitlines() if x.startswith(start))
    return [c.strip() for c in line.strip("|").split("|")]


def test_a_row_is_filled_from_its_files_with_hand_computed_statistics(tree):
    text = results.render(tree)
    # recommended B, 1 obstacle: seed 0 [S S F S], seed 1 [S S S S] on the same 4 scenes
    cells = _row(text, "| recommended (2) | 1 |")
    p = 7 / 8
    assert cells[2:7] == ["87.5%", "0.0%", "12.5%", "87.5%", "87.5 ± 17.7%"]  # per seed 75, 100
    assert math.isclose(np.std([0.75, 1.0], ddof=1), 0.1768, abs_tol=1e-4)
    den = 1 + Z * Z / 8
    mid, half = p + Z * Z / 16, Z * math.sqrt(p * (1 - p) / 8 + Z * Z / 256)
    assert cells[7] == f"87.5% [{100 * (mid - half) / den:.1f}, {100 * (mid + half) / den:.1f}]"
    m = np.array([1, 1, 0.5, 1])  # scene means over the two seeds
    assert cells[8] == f"{100 * math.sqrt(((m - p) ** 2).sum() / (4 * 3)):.1f}"
    assert cells[9:] == ["2", "8"]
    # 2 obstacles: near-goal stops count in success + near goal
    assert _row(text, "| recommended (2) | 2 |")[2:6] == ["62.5%", "25.0%", "12.5%", "87.5%"]
    # recipe=paper: only its own checkpoint's trials, though the file pools all three
    cells = _row(text, "| `recipe=paper` (1) | 3 |")
    assert cells[2:5] == ["0.0%", "25.0%", "75.0%"] and cells[9:] == ["1", "4"]
    assert "| `obs=state` (3) | 1, 2, 3 | not run |" in text  # no file: not run
    assert _row(text, "| floor: zero residual (RMPflow alone) (7) |")[1:4] == [
        "20.0%",
        "0.0%",
        "80.0%",
    ]
    assert "| recommended, RPL (3) | not run |" in text
    # each row's commands, and the prior numbers marked as such
    assert (
        "2. `python -m rmpl.train experiment=rpl_multi seed=0..4`, then `python -m rmpl.eval experiment=generalize_counts eval.scenes=test`"
        in text
    )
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
    assert main(["results", "--out", str(out), "--root", str(tree)]) == 0
    rows = lambda t: [x for x in t.splitlines() if x.startswith("|")]  # noqa: E731
    assert rows(out.read_text()) == rows(results.render(tree))
    png = tree / "docs" / "img" / "results_B.png"  # B has measured rows; C has none
    assert (
        png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "](img/results_B.png)" in out.read_text()
    )
    assert not (tree / "docs" / "img" / "results_C.png").exists()
    assert "wrote" in capsys.readouterr().out


def test_a_broken_eval_file_is_one_line_and_exit_2(tree, capsys):
    bad = tree / "sweeps/rpl_multi/seed=0/eval_generalize_counts,eval.scenes=test.json"
    bad.write_text("{not json")
    with pytest.raises(SystemExit) as e:
        main(["results", "--out", str(tree / "r.md"), "--root", str(tree)])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and err.startswith("error:") and str(bad) in err and "\n" not in err


def test_the_committed_page_holds_every_table_and_fits():
    text = (ROOT / "docs" / "results.md").read_text()
    for t in ("## A:", "## B:", "## C:"):
        assert t in text
    assert len(text.splitlines()) <= 250
