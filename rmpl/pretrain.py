"""``python -m rmpl.pretrain [env.image_size=64] [vision.latent_dim=16] ...``: the visual latent model.

Collects (or reuses) a Brownian-motion dataset through the env + RMPflow stack into
``outputs/vae/data_<px>px_<dataset key>/`` (shared by all VAEs trained on the same images; a
``dataset/`` folder inside the VAE's own folder, as older versions wrote, is used when present),
trains the beta-VAE (paper Appendix A.1, plus the options of ``conf/vision/vae.yaml``) and writes
into ``outputs/vae/<settings key>/``::

    vae.pt  reconstructions.png  traversal.png  metrics.json

``metrics.json`` holds the reconstruction error, KL per latent dimension and the held-out linear
probe's R^2 from z to obstacle and goal positions (images the VAE never trained on).
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import time
from pathlib import Path

import torch
from omegaconf import DictConfig

from rmpl.config import hydra_app
from rmpl.settings import RmpSettings, RunSettings, VisionSettings, task_config


def position_labels(data, label_weight: float) -> dict:
    """``train_vae`` arguments of the position head (rmpl.vision.train_vae): labels (N, 3 + 3M) =
    [goal_pos, obstacle slot positions], the mask zero on empty slots; nothing when off."""
    if label_weight <= 0:
        return {}
    n = data["goal_pos"].shape[0]
    ob = data["obstacles_pos"].float().reshape(n, -1)
    m = data["obstacle_mask"].bool().repeat_interleave(3, dim=1)
    labels = torch.cat([data["goal_pos"].float(), ob], 1)
    mask = torch.cat([torch.ones(n, 3, dtype=torch.bool), m], 1)
    return {"labels": labels, "label_mask": mask, "label_weight": label_weight}


def threads_warning(load: float, cpus: int, threads: int) -> str | None:
    """A warning when ``threads`` training threads meet cores other jobs keep busy.

    ``load``: the 1-minute load average, which counts this process too (it was collecting
    images just before). Two OpenMP threads on a machine whose other core is taken wait on
    each other: ``vision.num_threads=2`` then trained 4-6x slower than 1 on a 2-core machine
    (rmpl/vision/train_vae.py, "Speed")."""
    others = max(0.0, load - 1.0)
    if threads <= 1 or others <= cpus - threads + 0.5:
        return None
    return (
        f"[rmpl.pretrain] warning: about {others:.1f} of {cpus} cores are busy with other jobs; "
        f"with vision.num_threads={threads} the VAE trains several times slower than with "
        "vision.num_threads=1 (the cache key does not include it)"
    )


def pretrain(
    task,
    rmp,
    vision: VisionSettings,
    *,
    out_dir: Path,
    settings: dict,
    data_dir: Path | None = None,
    progress: bool = True,
    seed: int = 0,
) -> dict:
    """Collect or reuse the dataset (``data_dir``; default ``out_dir/dataset``) through the
    env and the tree ``rmp`` (:class:`rmpl.settings.RmpSettings` or a dict), train with
    ``vision``, probe, write the checkpoint, figures and ``metrics.json`` into ``out_dir``;
    returns the metrics. ``settings``: the cache key's settings (:func:`rmpl.vision.cache.vae_settings`)."""
    from rmpl.vision.collect import collect_brownian
    from rmpl.vision.dataset import (
        collection_time,
        load_dataset,
        record_collection_time,
        save_dataset,
    )
    from rmpl.vision.figures import reconstruction_grid, traversal_grid
    from rmpl.vision.probe import probe_vae
    from rmpl.vision.train_vae import scene_ids, train_vae
    from rmpl.vision.vae import save_vae

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    if (out_dir / "dataset").exists() or data_dir is None:
        data_dir = out_dir / "dataset"
    data_dir = Path(data_dir)
    data_dir.parent.mkdir(parents=True, exist_ok=True)
    with (data_dir.parent / f".{data_dir.name}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one collection per dataset, even across VAE settings
        reused = data_dir.exists()
        if reused:
            data = load_dataset(data_dir)
            print(f"[rmpl.pretrain] reusing dataset {data_dir} ({data.batch_size[0]} images)")
        else:
            data = collect_brownian(
                task, rmp=rmp, size=vision.dataset_size, episode_length=vision.episode_length,
                seed=seed, theta=vision.ou_theta, sigma=vision.ou_sigma, progress=progress,
            )  # fmt: skip
            tmp = data_dir.with_name(data_dir.name + ".tmp")
            shutil.rmtree(tmp, ignore_errors=True)
            save_dataset(data, tmp)
            os.replace(tmp, data_dir)  # a crash never leaves half a dataset under the final name
            record_collection_time(data_dir, time.time() - t0)
            data = load_dataset(data_dir)
    # what the data cost, also when another fit collected it (None: collected unrecorded)
    t_collect = collection_time(data_dir)
    t1 = time.time()
    warn = threads_warning(os.getloadavg()[0], os.cpu_count() or 1, vision.num_threads)
    if warn:
        print(warn, flush=True)
    model, hist = train_vae(
        data["pixels"].contiguous(), latent_dim=vision.latent_dim, beta_max=vision.beta_max,
        anneal_steps=vision.anneal_steps, epochs=vision.epochs, batch_size=vision.batch_size,
        lr=vision.lr, seed=seed, progress=progress, recon_weight=vision.recon_weight or "none",
        weight_scale=float(vision.weight_scale), weight_threshold=float(vision.weight_threshold),
        free_bits=float(vision.free_bits), num_threads=vision.num_threads,
        groups=scene_ids(data["goal_pos"]),  # held-out images come from held-out scenes
        **position_labels(data, float(vision.label_weight)),
    )  # fmt: skip
    t_train = time.time() - t1
    metrics = probe_vae(model, data, hist["train_idx"], hist["val_idx"])
    metrics.update(collect_s=t_collect, collect_reused=reused, train_s=t_train, settings=settings,
                   dataset=str(data_dir))  # fmt: skip
    save_vae(
        out_dir / "vae.pt",
        model,
        meta={
            "settings": settings,
            "metrics": {k: v for k, v in metrics.items() if not isinstance(v, list)},
        },
    )
    val = data["pixels"][hist["val_idx"][:16]]
    reconstruction_grid(model, val, out_dir / "reconstructions.png")
    traversal_grid(model, val[0], out_dir / "traversal.png", kl_per_dim=metrics.get("kl_per_dim"))
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, default=float))
    print(
        f"[rmpl.pretrain] {out_dir}: R^2 goal {metrics.get('r2/goal_pos', float('nan')):.3f}, "
        f"obstacle (single-obstacle images) {metrics.get('r2/obstacle_single', float('nan')):.3f}, "
        f"obstacle slots {metrics.get('r2/obstacles_pos', float('nan')):.3f}; "
        f"collect {'unrecorded' if t_collect is None else f'{t_collect:.0f}s'}"
        f"{' (reused)' if reused else ''}, train {t_train:.0f}s"
    )
    return metrics


def ensure_vae(task, vision: VisionSettings, rmp, *, checkpoint=None, progress: bool = True):
    """(VAE in eval mode, info dict) for a vision run: ``checkpoint`` (``obs.vae_checkpoint``)
    when given, else the cached VAE with the run's settings, pretrained into the cache first when
    there is none (:func:`pretrain`; parallel sweep jobs: one pretrains, the others wait)."""
    import fcntl

    from rmpl.vision.cache import (
        cache_dir,
        dataset_dir,
        find_vae,
        global_rng_kept,
        load_named_vae,
        vae_settings,
    )

    latent = vision.latent_dim
    if checkpoint:
        return load_named_vae(checkpoint, task, latent)
    settings = vae_settings(task, vision)
    found = find_vae(task, settings, latent)
    if found is not None:
        print(f"[rmpl] using cached VAE {found[1]['path']}")
        return found
    d = cache_dir(settings)
    d.mkdir(parents=True, exist_ok=True)
    with (d / ".lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if find_vae(task, settings, latent) is None:
            print(
                f"[rmpl] no VAE with these settings yet; pretraining one into {d} (rmpl.pretrain)"
            )
            with global_rng_kept():  # a cache miss must not change the run (docstring there)
                pretrain(
                    task, rmp, vision, out_dir=d, settings=settings,
                    data_dir=dataset_dir(settings), progress=progress,
                )  # fmt: skip
    vae, info = find_vae(task, settings, latent)
    return vae, {**info, "source": "pretrained"}


def pretrain_from_config(cfg: DictConfig, out_dir: Path) -> dict:
    """``rmpl.pretrain``'s task: the VAE for ``cfg``'s env and vision settings, into the cache."""
    from rmpl.vision.cache import cache_dir, dataset_dir, vae_settings

    run = RunSettings.from_cfg(cfg)
    task = task_config(cfg.env, pixels=True)
    vision = VisionSettings.from_cfg(cfg)
    rmp = RmpSettings.from_cfg(cfg)
    torch.set_num_threads(vision.num_threads)
    settings = vae_settings(task, vision, seed=run.seed)
    return pretrain(
        task, rmp, vision, out_dir=cache_dir(settings), settings=settings,
        data_dir=dataset_dir(settings), seed=run.seed, progress=bool(cfg.trainer.progress),
    )  # fmt: skip


main = hydra_app(pretrain_from_config, "pretrain")

if __name__ == "__main__":
    main()
