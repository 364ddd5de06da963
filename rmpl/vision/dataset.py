"""The pretraining dataset on disk: a TensorDict memory map.

Layout (batch size [N]; extra keys are kept as they are):
    pixels          (N, H, W, 3) uint8    camera images, H == W
    obstacles_pos   (N, M, 3)   float32   obstacle centres (world frame), M slots (M = 3)
    obstacle_mask   (N, M)      bool      which slots hold an obstacle
    num_obstacles   (N,)        int64
    goal_pos        (N, 3)      float32
:func:`save_dataset` writes ``td`` as a memmap folder (``TensorDict.memmap``);
:func:`load_dataset` opens it again (lazily, from disk) and checks the layout.
:func:`record_collection_time` keeps the wall-clock a collection took beside it
(``PATH.time.json``), so a fit that reuses the dataset reports what the data cost
(:func:`collection_time`); the set perception's collection file uses the same record.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase


def check_dataset(td: TensorDictBase) -> TensorDictBase:
    """Raise ValueError when ``td`` does not follow the layout above; return it."""
    if "pixels" not in td.keys():
        raise ValueError(f"dataset has no 'pixels' entry (keys: {sorted(td.keys())})")
    px = td["pixels"]
    if px.dtype != torch.uint8 or px.ndim != 4 or px.shape[-1] != 3 or px.shape[1] != px.shape[2]:
        raise ValueError(
            f"dataset 'pixels' must be uint8 (N, S, S, 3), got {px.dtype} {tuple(px.shape)}"
        )
    if td.batch_dims != 1:
        raise ValueError(f"dataset batch size must be [N], got {list(td.batch_size)}")
    if "obstacles_pos" in td.keys() and "obstacle_mask" in td.keys():
        if td["obstacle_mask"].shape != td["obstacles_pos"].shape[:-1]:
            raise ValueError("dataset 'obstacle_mask' must be (N, M) for 'obstacles_pos' (N, M, 3)")
    return td


def save_dataset(td: TensorDictBase, path: str | os.PathLike) -> Path:
    """Write ``td`` (layout above) as a memory-mapped TensorDict folder at ``path``."""
    check_dataset(td)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    td.memmap(prefix=path)
    return path


def load_dataset(path: str | os.PathLike) -> TensorDict:
    """Open the memmap folder written by :func:`save_dataset` (or ``td.memmap_(path)``)."""
    path = Path(path)
    if not (path / "meta.json").is_file():
        raise FileNotFoundError(f"{path} is not a TensorDict memmap folder (no meta.json)")
    return check_dataset(TensorDict.load_memmap(path))


def _time_file(path: Path) -> Path:
    return path.with_name(path.name + ".time.json")


def record_collection_time(path: str | os.PathLike, seconds: float) -> None:
    """Record beside the dataset ``path`` (a folder or a file) that collecting it took ``seconds``."""
    f = _time_file(Path(path))
    tmp = f.with_name(f.name + ".tmp")
    tmp.write_text(json.dumps({"collect_s": float(seconds)}) + "\n")
    tmp.replace(f)


def collection_time(path: str | os.PathLike) -> float | None:
    """The seconds :func:`record_collection_time` recorded for ``path``; None when none was."""
    try:
        return float(json.loads(_time_file(Path(path)).read_text())["collect_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
