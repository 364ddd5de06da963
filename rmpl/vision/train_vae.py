"""Training of the beta-VAE on collected images (Appendix A.1: Adam, lr 1e-3, batch 128).

One held-out split is drawn once (``val_fraction`` of the images, seeded; whole scenes when
``groups`` is given, as ``rmpl.pretrain`` does); the VAE never
trains on it, and :func:`rmpl.vision.probe.probe_vae` evaluates on exactly those images
(their indices are returned in ``history["val_idx"]``). Beta follows
:class:`rmpl.vision.vae.BetaSchedule` per optimiser step.

Optional (see :mod:`rmpl.vision.vae`): a foreground-weighted reconstruction loss
(``recon_weight`` = "background" | "saturation" | "saturation_shadow", ``weight_scale``, ``weight_threshold``; the
background is the per-pixel median of the training split), a free-bits KL (``free_bits``) and a
position head (``label_weight`` = lambda > 0 with ``labels``; not in the paper, which trains the
VAE on images alone): a linear map ``W mu + b`` from the latent mean to the simulator's labels
(goal position and obstacle slot positions, standardised on the training split), trained with
the VAE on

    L_label = lambda * sum_j m_ij (W mu_i + b - y_ij)^2       (mean over the batch)

``m_ij`` masks empty obstacle slots. The labels are the ones the collection records anyway; the
held-out probes stay on held-out scenes, and the head is discarded (the policy reads z only).
The validation figures in ``history`` are always the plain (unweighted) loss, so runs with
different weights compare.

Speed (this 2-core machine, 64x64, batch 128; ``python -m rmpl.bench vision``):
    idle machine, 2 threads   ~0.12 s/step (~1000 img/s): 30k images (27k train) x 8 epochs
                              = 1680 steps in ~3.5 min
    busy machine, 1 thread    ~0.2 s/step (~630 img/s): ~6 min
    busy machine, 2 threads   ~1.3-2 s/step (60-100 img/s): a measured 37 min for the same run --
                              with the other core taken, two OpenMP threads wait on each other.
So pass ``num_threads=1`` when anything else runs on the machine.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager

import torch

from rmpl.vision.vae import BetaSchedule, BetaVAE, background_image, pixel_weights, vae_loss

DEFAULT_EPOCHS = 8


HISTORY_KEYS = (
    "epoch", "step", "beta", "train_loss", "train_recon", "train_kl",
    "val_loss", "val_recon", "val_kl", "seconds",
)  # fmt: skip


@contextmanager
def _num_threads(n: int | None):
    old = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def split_indices(
    n: int, val_fraction: float, seed: int, groups: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """(train_idx, val_idx): a seeded partition of range(n) with about ceil(f n) held out.

    ``groups`` (n,) int: the scene each image comes from. Whole scenes are held out (drawn in a
    seeded random order until ceil(f n) images are reached), so no held-out image shares a goal
    or an obstacle pose with a training image. ``None``: images are drawn independently.
    """
    if not 0.0 < val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in (0, 1), got {val_fraction}")
    n_val = max(1, math.ceil(val_fraction * n))
    if n - n_val < 2:
        raise ValueError(f"need at least {n_val + 2} images for a train/val split, got {n}")
    gen = torch.Generator().manual_seed(seed)
    if groups is None:
        perm = torch.randperm(n, generator=gen)
        return perm[n_val:].sort().values, perm[:n_val].sort().values
    groups = torch.as_tensor(groups).reshape(-1)
    if len(groups) != n:
        raise ValueError(f"groups must have one entry per image ({n}), got {len(groups)}")
    uniq, inverse, counts = torch.unique(groups, return_inverse=True, return_counts=True)
    if len(uniq) < 2:
        raise ValueError("a scene-level split needs images from at least 2 scenes")
    order = torch.randperm(len(uniq), generator=gen)
    # hold out whole scenes in this order until n_val images; keep at least one for training
    n_held = int(torch.searchsorted(counts[order].cumsum(0), n_val).clamp(max=len(uniq) - 2)) + 1
    held = torch.zeros(len(uniq), dtype=torch.bool)
    held[order[:n_held]] = True
    is_val = held[inverse]
    idx = torch.arange(n)
    return idx[~is_val], idx[is_val]


def scene_ids(goal_pos: torch.Tensor) -> torch.Tensor:
    """(N,) int: one id per distinct goal position (each collection episode is one scene with
    its own random goal, so equal goals mean the same scene)."""
    _, inverse = torch.unique(torch.as_tensor(goal_pos).reshape(len(goal_pos), -1), dim=0,
                              return_inverse=True)  # fmt: skip
    return inverse


@torch.no_grad()
def evaluate(model: BetaVAE, images: torch.Tensor, beta: float, batch_size: int = 512) -> dict:
    """Mean per-image {loss, recon, kl} with z = mu (no sampling), the model in eval mode."""
    was_training = model.training
    model.eval()
    tot = {"loss": 0.0, "recon": 0.0, "kl": 0.0}
    for i in range(0, len(images), batch_size):
        xb = images[i : i + batch_size]
        loss, parts = vae_loss(model, xb, beta, sample=False)
        n = len(xb)
        tot["loss"] += float(loss) * n
        tot["recon"] += float(parts["recon"]) * n
        tot["kl"] += float(parts["kl"]) * n
    model.train(was_training)
    return {k: v / len(images) for k, v in tot.items()}


def train_vae(
    images: torch.Tensor,
    *,
    latent_dim: int = 16,
    beta_max: float = 1.0,
    anneal_steps: int | None = None,
    schedule: str = "linear",
    epochs: int | None = DEFAULT_EPOCHS,
    steps: int | None = None,
    batch_size: int = 128,
    lr: float = 1e-3,
    val_fraction: float = 0.1,
    seed: int = 0,
    device: str | torch.device = "cpu",
    num_threads: int | None = 2,
    progress: bool = True,
    recon_weight: str = "none",
    weight_scale: float = 0.0,
    weight_threshold: float = 0.1,
    free_bits: float = 0.0,
    groups: torch.Tensor | None = None,
    labels: torch.Tensor | None = None,
    label_mask: torch.Tensor | None = None,
    label_weight: float = 0.0,
) -> tuple[BetaVAE, dict]:
    """Train a :class:`BetaVAE` on uint8 images (N, H, W, 3), H == W a multiple of 32.

    Length: ``steps`` optimiser steps if given, else ``epochs`` passes over the training split.
    ``anneal_steps`` (KL warm-up length) defaults to a third of all steps.
    ``num_threads`` sets torch's intra-op threads during training (restored afterwards).
    ``recon_weight`` / ``weight_scale`` / ``weight_threshold``: the per-pixel reconstruction
    weights of :func:`rmpl.vision.vae.pixel_weights` ("none": the paper's plain loss);
    ``free_bits``: the free-bits KL floor per dimension in nats (0: plain KL).
    ``groups``: scene id per image; the held-out split is then whole scenes (:func:`split_indices`).
    ``labels`` (N, L) / ``label_mask`` (N, L) bool / ``label_weight``: the position head of the
    module docstring (off at ``label_weight = 0``).

    Returns ``(model, history)``; the model is in eval mode on ``device``; ``history`` has
    per-epoch lists ``epoch, step, beta, train_loss, train_recon, train_kl, val_loss,
    val_recon, val_kl, seconds`` (val figures use z = mu and the epoch's last beta), plus
    ``train_idx`` / ``val_idx`` (LongTensors into ``images``), ``image_size``, ``latent_dim``,
    ``total_seconds`` and the settings used.
    """
    images = torch.as_tensor(images)
    if images.dtype != torch.uint8 or images.ndim != 4 or images.shape[-1] != 3:
        raise ValueError(
            f"images must be uint8 (N, H, W, 3), got {images.dtype} {tuple(images.shape)}"
        )
    n, h, w, _ = images.shape
    if h != w:
        raise ValueError(f"images must be square, got {h}x{w}")
    train_idx, val_idx = split_indices(n, val_fraction, seed, groups)
    n_train = len(train_idx)
    steps_per_epoch = max(1, n_train // batch_size)  # drop the ragged last batch (BatchNorm)
    if steps is None:
        if epochs is None:
            raise ValueError("give epochs or steps")
        steps = epochs * steps_per_epoch
    if anneal_steps is None:
        anneal_steps = steps // 3
    betas = BetaSchedule(beta_max=beta_max, anneal_steps=anneal_steps, kind=schedule)
    device = torch.device(device)

    hist: dict = {k: [] for k in HISTORY_KEYS}
    with (
        _num_threads(num_threads if device.type == "cpu" else None),
        torch.random.fork_rng(devices=[]),
    ):
        torch.manual_seed(seed)
        model = BetaVAE(image_size=h, latent_dim=latent_dim).to(device).train()
        params = list(model.parameters())
        head = None
        if label_weight > 0:
            if labels is None:
                raise ValueError("label_weight > 0 needs labels")
            y_all = torch.as_tensor(labels, dtype=torch.float32)
            m_all = (
                torch.ones_like(y_all, dtype=torch.bool)
                if label_mask is None
                else torch.as_tensor(label_mask, dtype=torch.bool)
            )
            y_tr, m_tr = y_all[train_idx], m_all[train_idx].float()
            cnt = m_tr.sum(0).clamp_min(1.0)
            mean = (y_tr * m_tr).sum(0) / cnt
            std = (((y_tr - mean) ** 2 * m_tr).sum(0) / cnt).sqrt().clamp_min(1e-6)
            y_tr = ((y_tr - mean) / std * m_tr).to(device)
            m_tr = m_tr.to(device)
            head = torch.nn.Linear(latent_dim, y_all.shape[1]).to(device)
            params += list(head.parameters())
        opt = torch.optim.Adam(params, lr=lr)
        gen = torch.Generator().manual_seed(seed + 1)
        train_images = images[train_idx]  # a copy in RAM (also reads a memmap once)
        val_images = images[val_idx].to(device)
        background = (
            background_image(train_images).to(device)
            if recon_weight in ("background", "saturation_shadow")
            else None
        )
        pixel_weights(val_images[:1], recon_weight, weight_scale, weight_threshold, background)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=steps, desc="beta-VAE", unit="step", dynamic_ncols=True)
        t0 = time.perf_counter()
        step, epoch = 0, 0
        while step < steps:
            perm = torch.randperm(n_train, generator=gen)
            acc = torch.zeros(3)
            nb = 0
            for b in range(steps_per_epoch):
                if step >= steps:
                    break
                idx = perm[b * batch_size : (b + 1) * batch_size]
                xb = train_images[idx].to(device)
                beta = betas(step)
                wb = pixel_weights(xb, recon_weight, weight_scale, weight_threshold, background)
                loss, parts = vae_loss(model, xb, beta, weight=wb, free_bits=free_bits)
                if head is not None:
                    err = (head(parts["mu"]) - y_tr[idx]).square() * m_tr[idx]
                    loss = loss + label_weight * err.sum(1).mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                acc += torch.stack([loss.detach(), parts["recon"], parts["kl"]]).cpu()
                nb += 1
                step += 1
                if bar is not None:
                    bar.update(1)
                    if step % 10 == 0:
                        bar.set_postfix(
                            recon=f"{float(parts['recon']):.1f}",
                            kl=f"{float(parts['kl']):.2f}",
                            beta=f"{beta:.2f}",
                        )
            epoch += 1
            val = evaluate(model, val_images, betas(step - 1))
            model.train()
            tr = (acc / max(nb, 1)).tolist()
            for k, v in zip(
                HISTORY_KEYS,
                (
                    epoch,
                    step,
                    betas(step - 1),
                    *tr,
                    val["loss"],
                    val["recon"],
                    val["kl"],
                    time.perf_counter() - t0,
                ),
            ):
                hist[k].append(v)
        if bar is not None:
            bar.close()
    model.eval()
    hist.update(
        train_idx=train_idx,
        val_idx=val_idx,
        image_size=h,
        latent_dim=latent_dim,
        total_seconds=time.perf_counter() - t0,
        steps=steps,
        epochs=epoch,
        batch_size=batch_size,
        lr=lr,
        beta_max=beta_max,
        anneal_steps=anneal_steps,
        schedule=schedule,
        recon_weight=recon_weight,
        weight_scale=weight_scale,
        weight_threshold=weight_threshold,
        free_bits=free_bits,
        label_weight=label_weight,
        seed=seed,
        n_train=n_train,
        n_val=len(val_idx),
    )
    return model, hist
