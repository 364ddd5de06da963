"""Which VAE a vision run uses: a named checkpoint or a cached one with matching settings (a
lookup only: on a miss the entry point pretrains one with :func:`rmpl.pretrain.ensure_vae`; never
a silent random encoder).

The cache key hashes everything that changes what the encoder sees or produces: image size,
camera, obstacle shapes, the dataset (size, episode length, OU noise, seed) and every training
setting (latent size, beta and its warm-up, epochs, batch size, learning rate, the reconstruction
weighting and free bits). Cached VAEs live in ``outputs/vae/<key>/`` with their figures and
metrics (``rmpl.pretrain`` writes them). The dataset has a key of its own (only the settings that
change the images: :data:`DATASET_KEYS`), so VAEs trained with different settings on the same
images share one collection in ``outputs/vae/data_<px>px_<key>/``.
"""

from __future__ import annotations

import hashlib
import json
import random
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path

from rmpl.env import TaskConfig
from rmpl.env.scene import Arena
from rmpl.errors import UsageError
from rmpl.settings import VisionSettings

VAE_ROOT = Path("outputs") / "vae"


@contextmanager
def global_rng_kept() -> Iterator[None]:
    """Restore torch's (CPU and CUDA), NumPy's and Python's global RNG states on exit.

    For work a run does only on a cache miss (pretraining a VAE, fitting its readout): without
    it the first run of a command would draw from RNG streams that pretraining had moved, and
    differ from every rerun of the same command, which finds the cache."""
    import numpy as np
    import torch

    np_state, py_state = np.random.get_state(), random.getstate()
    with torch.random.fork_rng():
        try:
            yield
        finally:
            np.random.set_state(np_state)
            random.setstate(py_state)


# the settings that change the collected images (the rest only change the training)
DATASET_KEYS = (
    "image_size", "camera", "obstacle_shapes", "dataset_size", "episode_length",
    "ou_theta", "ou_sigma", "seed", "shadows",
)  # fmt: skip
# the defaults of settings added after VAEs were cached: a vision config without them (an older
# run's config.yaml) means the old behaviour
TRAIN_DEFAULTS = {
    "recon_weight": "none",
    "weight_scale": 0.0,
    "weight_threshold": 0.1,
    "free_bits": 0.0,
}
# settings added later still: in the key only when not at their default, so that the keys of
# VAEs cached before them stay valid
OPTIONAL_DEFAULTS = {"label_weight": 0.0}


def vae_settings(task: TaskConfig, vision: VisionSettings, seed: int = 0) -> dict:
    """What the cache key hashes (module docstring), from the env and the ``vision`` settings."""
    if task.image_size % 32:
        raise UsageError(
            f"env.image_size={task.image_size}: the beta-VAE needs a multiple of 32 (64 or 128)"
        )
    keep = (
        "latent_dim",
        "beta_max",
        "anneal_steps",
        "epochs",
        "batch_size",
        "lr",
        "dataset_size",
        "episode_length",
        "ou_theta",
        "ou_sigma",
    )
    vision = {**TRAIN_DEFAULTS, **asdict(vision)}
    if vision["recon_weight"] in (None, "none") or float(vision["weight_scale"]) == 0:
        # all of these are the plain loss: one key
        vision.update(recon_weight="none", weight_scale=0.0, weight_threshold=0.1)
    return {
        "image_size": task.image_size,
        "camera": {
            "pos": list(Arena.FRONT_CAM_POS),
            "target": list(Arena.FRONT_CAM_TARGET),
            "fovy": Arena.FRONT_CAM_FOVY,
        },
        "obstacle_shapes": sorted(set(task.obstacle_shapes)),
        # only when on, so that the keys of shadowless VAEs made before the option stay valid
        **({"shadows": True} if task.shadows else {}),
        **{k: vision[k] for k in keep},
        **{k: vision[k] for k in TRAIN_DEFAULTS},
        **{
            k: float(vision[k])
            for k, v0 in OPTIONAL_DEFAULTS.items()
            if float(vision.get(k, v0)) != v0
        },
        "seed": seed,
        "split": "scene",  # held-out images come from held-out scenes (rmpl.pretrain)
    }


def _key(settings: dict) -> str:
    return hashlib.sha1(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]


def cache_dir(settings: dict, root: Path = VAE_ROOT) -> Path:
    return root / f"vae_{settings['image_size']}px_z{settings['latent_dim']}_{_key(settings)}"


def dataset_dir(settings: dict, root: Path = VAE_ROOT) -> Path:
    """The collected images for ``settings`` (shared by every VAE trained on the same images)."""
    data = {k: settings[k] for k in DATASET_KEYS if k in settings}
    return root / f"data_{settings['image_size']}px_{_key(data)}"


def load_named_vae(path, task: TaskConfig, latent_dim: int):
    """(VAE in eval mode, info dict) of ``obs.vae_checkpoint=path``; a bad file is a usage error."""
    from rmpl.vision.vae import CheckpointError, load_vae

    try:
        vae, meta = load_vae(path, expect_image_size=task.image_size, expect_latent_dim=latent_dim)
    except (CheckpointError, FileNotFoundError) as e:
        raise UsageError(f"obs.vae_checkpoint={path}: {e}") from None
    return vae, {"source": "checkpoint", "path": str(path), "meta": meta}


def find_vae(task: TaskConfig, settings: dict, latent_dim: int):
    """(VAE in eval mode, info dict) of the cached VAE with these :func:`vae_settings`, or None
    when there is none yet (a lookup: it never pretrains)."""
    from rmpl.vision.vae import load_vae

    ckpt = cache_dir(settings) / "vae.pt"
    if not ckpt.exists():
        return None
    vae, _ = load_vae(ckpt, expect_image_size=task.image_size, expect_latent_dim=latent_dim)
    return vae, {"source": "cache", "path": str(ckpt), "settings": settings}


__all__ = [
    "cache_dir", "dataset_dir", "find_vae", "global_rng_kept", "load_named_vae", "vae_settings",
]  # fmt: skip
