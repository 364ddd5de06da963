"""docs/data/: the results page's data, the small files git tracks (docs/data/README.md).

Training runs (``sweeps/``) and evaluations (``outputs/eval/``) stay on the machine that made
them; git ignores both. A final evaluation on the test scenes (``eval.scenes=test``) copies what
the results page is built from into the data folder, with the same layout:

- ``runs/EXPERIMENT/OVERRIDES/``: per evaluated run under ``sweeps/``, :data:`RUN_FILES` (its
  settings, end-of-training record, episode and validation logs, phase clock, and every
  ``eval_*.json`` copy beside its checkpoint): never a checkpoint, replay buffer or recording;
- ``eval/NAME/OVERRIDES/eval.json``: an evaluation of no run (a floor: ``policy=zero``,
  ``oracle``, ...), whose trials no run folder holds;
- ``pretrain/KIND/NAME/metrics.json``: each pretrained model an archived run reads (its VAE under
  ``outputs/vae/``, its set CNN under ``outputs/perception/``): settings, quality and the
  pretraining's wall-clock, once however many runs share it; the run's ``pretrained.json`` names
  them (``{"vae": "vae/NAME", "perception": "perception/NAME"}``).

``python -m rmpl.report results`` reads only this folder, so a clean checkout rebuilds the page.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

DATA = Path("docs/data")
# a run's result files, as globs relative to its folder
RUN_FILES = ("config.yaml", "finished", "episodes.jsonl", "evals.jsonl", "eval_*.json",
             "logs/scalars/perf/time_*_s.csv")  # fmt: skip


def _under(path: Path, top: Path) -> Path | None:
    """``path`` relative to ``top`` (both resolved), or None when it is not below it."""
    try:
        return path.resolve().relative_to(top.resolve())
    except ValueError:
        return None


def _copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.copyfile(src, tmp)
    tmp.replace(dst)


def archive_run(run_dir: Path, data: Path = DATA, sweeps: Path = Path("sweeps")) -> Path | None:
    """Copy the result files of the run in ``run_dir`` to ``data/runs/...``; the folder they went
    to, or None for a run outside ``sweeps`` (``outputs/train/``: scratch, never archived)."""
    rel = _under(run_dir, sweeps)
    if rel is None or not rel.parts:
        return None
    dst = data / "runs" / rel
    for pattern in RUN_FILES:
        for f in sorted(run_dir.glob(pattern)):
            if f.is_file():
                _copy(f, dst / f.relative_to(run_dir))
    return dst


def archive_eval(
    out_dir: Path, data: Path = DATA, evals: Path = Path("outputs/eval")
) -> Path | None:
    """Copy ``out_dir/eval.json`` to ``data/eval/...``; the file written, or None for an output
    folder outside ``evals``."""
    rel = _under(out_dir, evals)
    if rel is None or not rel.parts or not (out_dir / "eval.json").is_file():
        return None
    dst = data / "eval" / rel / "eval.json"
    _copy(out_dir / "eval.json", dst)
    return dst


def _clocked(metrics: Path) -> bool:
    """Whether the metrics.json ``metrics`` records both pretraining clocks."""
    try:
        m = json.loads(metrics.read_text())
    except (OSError, ValueError):
        return False
    return m.get("collect_s") is not None and m.get("train_s") is not None


def archive_pretrained(
    run_data: Path, models: dict[str, Path], data: Path = DATA, outputs: Path = Path("outputs")
) -> dict[str, str]:
    """Copy each ``models`` folder's metrics.json (a folder under ``outputs``) to
    ``data/pretrain/...`` and name them in ``run_data/pretrained.json`` (``run_data``: the run's
    folder under ``data/runs``); the names written. A model outside ``outputs`` or without a
    metrics.json is left out; a kept metrics.json that records both clocks is not replaced (the
    model is named by its settings: pretrained again, it is the same model, counted once)."""
    names = {}
    for kind, folder in sorted(models.items()):
        rel = _under(Path(folder), outputs)
        if rel is None or not (Path(folder) / "metrics.json").is_file():
            continue
        dest = data / "pretrain" / rel / "metrics.json"
        if not _clocked(dest):  # the first record with its clock stands: the model is its settings
            _copy(Path(folder) / "metrics.json", dest)
        names[kind] = rel.as_posix()
    if names:
        tmp = run_data / "pretrained.json.tmp"
        tmp.write_text(json.dumps(names, indent=2) + "\n")
        tmp.replace(run_data / "pretrained.json")
    return names
