"""A training run's state on disk: checkpoints, the RNG states they carry, and the logs a
resume cuts back to them.

``checkpoint.pt`` holds everything a resumed run needs to continue exactly (networks,
optimisers, counters, RNG states; the replay with its priorities lies beside it in
``replay_<episode>/``); ``best.pt`` the same without the replay. ``rmpl.train`` writes and
resumes them, ``rmpl.eval`` loads them, :func:`extend_run` seeds a new run with another's.
"""

from __future__ import annotations

import json
import os
import random
import shutil
from pathlib import Path

import numpy as np
import torch

from rmpl.config import flatten
from rmpl.errors import UsageError
from rmpl.perception.readout import LatentReadoutTransform
from rmpl.rollout import base_env_of


def save_checkpoint(run_dir: Path, state: dict, replay, name: str = "checkpoint.pt") -> None:
    """Atomic: replay to a fresh folder, then the state file via temp + rename, then clean up."""
    tag = f"replay_{state['episode']:07d}"
    rdir = run_dir / tag
    if replay is not None:
        if rdir.exists():
            shutil.rmtree(rdir)
        replay.dumps(rdir)
        state["replay_dir"] = tag
    tmp = run_dir / (name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, run_dir / name)
    if replay is None:
        return  # best.pt carries no replay: the last checkpoint's replay folder stays
    for old in run_dir.glob("replay_*"):
        if old.name != state["replay_dir"]:
            shutil.rmtree(old, ignore_errors=True)


def load_checkpoint(path: Path) -> dict:
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unreadable file is a corrupt checkpoint
        raise UsageError(
            f"checkpoint {path} is corrupt or truncated ({type(e).__name__}); delete it or the run dir to start over"
        ) from None


def rng_state(env) -> dict:
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
        "env": base_env_of(env).composer_env.random_state.get_state(),
        # per-episode offsets of obs.readout_noise (their own generators)
        "noise": [(t.gen.get_state(), t.offset.clone()) for t in noise_transforms(env)],
    }


def noise_transforms(env) -> list:
    return [t for t in getattr(env, "transform", []) if isinstance(t, LatentReadoutTransform)]


def set_rng_state(env, s: dict) -> None:
    torch.set_rng_state(s["torch"])
    np.random.set_state(s["numpy"])
    random.setstate(s["python"])
    base_env_of(env).composer_env.random_state.set_state(s["env"])
    for t, (gen, offset) in zip(noise_transforms(env), s.get("noise", [])):
        t.gen.set_state(gen)
        t.offset = offset


# settings an extended run may change (trainer.extend_from); anything else must match the source.
# The periodic evaluations do not change the training (tests/test_train.py), so their interval may;
# the thread counts are how fast, not what, it computes (a run trained on 2 threads may go on with 1).
EXTEND_MAY_CHANGE = (
    "trainer.total_steps", "trainer.eval_every", "trainer.extend_from", "trainer.progress",
    "threads", "vision.num_threads",
)  # fmt: skip


def extend_run(src: Path, run_dir: Path, config: dict) -> int:
    """Seed ``run_dir`` with run ``src``'s last checkpoint and history (``trainer.extend_from``),
    so that training resumes from it up to the larger ``trainer.total_steps``. Returns the step
    it starts from. Stops with a :class:`UsageError` naming the setting, and copies nothing, if
    ``src`` has no checkpoint, has reached the budget already, or was trained with other
    settings than ``config`` (this run's resolved configuration) (apart from :data:`EXTEND_MAY_CHANGE`; settings a run from before
    they existed lacks are not compared). The checkpoint is copied last (temp + rename), so a
    kill mid-copy leaves a directory that the same command copies into again."""
    name = f"trainer.extend_from={src}"
    ckpt = src / "checkpoint.pt"
    if not ckpt.is_file():
        raise UsageError(f"{name}: no checkpoint.pt there (not an rmpl.train run directory)")
    if src.resolve() == run_dir.resolve():
        raise UsageError(f"{name} is this run's own directory")
    state = load_checkpoint(ckpt)
    total = int(config["trainer"]["total_steps"])
    if state["step"] >= total:
        raise UsageError(
            f"{name}: that run is at step {state['step']}, not below trainer.total_steps={total}"
        )
    mine = flatten(config)
    for key, old in flatten(state["config"]).items():
        if key in mine and key not in EXTEND_MAY_CHANGE and mine[key] != old:
            raise UsageError(
                f"{name}: that run has {key}={old!r}, this one {mine[key]!r}; "
                f"only {' and '.join(EXTEND_MAY_CHANGE[:2])} may differ"
            )
    run_dir.mkdir(parents=True, exist_ok=True)
    skip = shutil.ignore_patterns("checkpoint.pt", "*.tmp", "finished", "eval_*.json", "recordings")
    for item in src.iterdir():
        if skip(str(src), [item.name]) or item.name in (".hydra", "config.yaml", "train.log"):
            continue
        if item.is_dir():
            shutil.copytree(item, run_dir / item.name, dirs_exist_ok=True)
        else:
            shutil.copy2(item, run_dir / item.name)
    (run_dir / "extended_from.json").write_text(
        json.dumps({"run": str(src), "step": state["step"], "episode": state["episode"]})
    )
    tmp = run_dir / "checkpoint.pt.tmp"
    shutil.copy2(ckpt, tmp)
    os.replace(tmp, run_dir / "checkpoint.pt")
    return int(state["step"])


def truncate_logs(run_dir: Path, episode: int, step: int) -> None:
    """After a kill, drop the records written after the checkpoint we resume from."""
    for name, keep in (
        ("episodes.jsonl", lambda r: r["episode"] < episode),
        ("evals.jsonl", lambda r: r["step"] <= step),
    ):
        f = run_dir / name
        if f.exists():
            rows = []
            for line in f.read_text().splitlines():
                try:
                    r = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if keep(r):
                    rows.append(line)
            f.write_text("".join(r + "\n" for r in rows))
    # TorchRL's CSV logger: one "step,value" row per call
    for f in (run_dir / "logs").rglob("*.csv"):
        rows = []
        for line in f.read_text().splitlines():
            try:
                if float(line.split(",", 1)[0]) <= step:
                    rows.append(line)
            except ValueError:
                rows.append(line)  # a header, if any
        f.write_text("".join(r + "\n" for r in rows))


def clear_logs(run_dir: Path) -> None:
    """A fresh start (no checkpoint): drop what a run killed before its first checkpoint wrote."""
    for name in ("episodes.jsonl", "evals.jsonl"):
        (run_dir / name).unlink(missing_ok=True)
    shutil.rmtree(run_dir / "logs", ignore_errors=True)
