"""The visual latent model: a beta-VAE (paper, Sec. 3.1 and Appendix A.1).

Architecture (Appendix A.1)
    encoder  five stride-2 convolutions with 6, 32, 64, 128, 256 output channels
             (kernel 4, padding 1, so each halves the side), each followed by
             ReLU and then BatchNorm2d; after them the map is 256 x (S/32) x (S/32)
             (2 x 2 at S=64, 4 x 4 at S=128) and is flattened.
    heads    mu      = tanh(BN1d(Linear(h)))          in (-1, 1)^d
             log_std = BN1d(Linear(h))
    decoder  the mirror image: Linear(d, 256 (S/32)^2) + ReLU, reshape, then five
             stride-2 transposed convolutions 256->128->64->32->6->3, each but the
             last followed by ReLU and BatchNorm2d; the last gives logits, and the
             image is sigmoid(logits) in [0, 1].

Image conversion (:func:`to_float_image`)
    uint8 (..., H, W, 3) -> float32 (B, 3, H, W) = x / 255 (channels moved first);
    float (..., 3, H, W) is taken as already in [0, 1] and channels-first.

Loss, per image, averaged over the batch (negative ELBO with a weight on KL)
    L = sum_pixels BCE(x, sigmoid(l)) + beta * KL(q(z|o) || N(0, I)),
    BCE(x, p) = -[x log p + (1 - x) log(1 - p)]   (Bernoulli decoder, as Higgins
    et al. 2017 for beta-VAE; x in [0,1] need not be binary: the minimum of the
    BCE at p = x is the entropy of x, a constant that does not move the optimum),
    KL_j = 1/2 (mu_j^2 + sigma_j^2 - 1) - log sigma_j,   sigma_j = exp(log_std_j).
    The reparametrised sample is z = mu + sigma * eps, eps ~ N(0, I).

Foreground-weighted reconstruction (optional, :func:`pixel_weights`; not in the paper)
    The goal (radius 3.5 cm) and the obstacles cover 10-60 of the 4096 pixels of a 64x64 image;
    under a plain per-pixel sum they are a rounding error next to the floor and the arm, and the
    VAE leaves them out of z. A per-pixel weight w_p multiplies the BCE,
        L_rec = sum_p w_p BCE(x_p, sigmoid(l_p)),   (the same w_p for the three channels)
    kind "background":  w_p = 1 + scale * 1[max_c |x_pc - b_pc| > threshold], b = the per-pixel
                        median of training images (the floor; the moving arm also differs from it);
    kind "saturation":  w_p = 1 + scale * 1[max_c x_pc - min_c x_pc > threshold] (the goal and
                        the obstacles are saturated colours, the arm is white and the floor grey);
    kind "saturation_shadow": the saturation mask OR 1[mean_c (b_pc - x_pc) > threshold / 2], the
                        pixels darker than the median image b (the shadows of ``env.shadows=true``,
                        which carry where an obstacle stands over the floor, and dark arm shading);
    kind "none":        w_p = 1 (the paper's loss).
    w depends on the target x only (it is a constant of the optimisation, no gradient).

Free bits (optional, Kingma et al. 2016): KL = sum_j max(lambda, mean_batch KL_j); a dimension
    whose batch-mean KL is below ``free_bits`` = lambda nats costs nothing, so the prior does not
    switch off weakly used dimensions. 0 (default) is the plain KL.

Beta schedule (:class:`BetaSchedule`), after Bowman et al. 2015 (KL annealing):
    linear    beta(t) = beta_max * min(1, t / T)
    sigmoid   beta(t) = beta_max * sigmoid(k (t / T - 1/2)), k = 10 (so ~0 at 0, ~beta_max at T)
    cyclical  (Fu et al. 2019) linear ramp over the first ``ratio`` of each of
              ``n_cycles`` periods of length T / n_cycles, then beta_max; after T, beta_max.
    constant  beta(t) = beta_max

Checkpoints (:func:`save_vae`, :func:`load_vae`) hold the weights, the
architecture (image size, latent size) and caller metadata (camera/env settings,
training statistics) in one ``torch.save`` file, loaded with ``weights_only=True``.
"""

from __future__ import annotations

import math
import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

ENC_CHANNELS = (6, 32, 64, 128, 256)
N_CONV = len(ENC_CHANNELS)
CKPT_FORMAT = "rmpl-beta-vae"
CKPT_VERSION = 1


class CheckpointError(ValueError):
    """A VAE checkpoint that cannot be used: corrupt, truncated, foreign, or mismatched."""


def to_float_image(x: torch.Tensor) -> torch.Tensor:
    """Images to the network's input: float32 (B, 3, H, W) in [0, 1].

    uint8 (..., H, W, 3) is divided by 255 and moved to channels-first; any
    leading dims are flattened into B (a single (H, W, 3) image gives B = 1).
    float (..., 3, H, W) is assumed in [0, 1] already; leading dims flattened.
    """
    if x.dtype == torch.uint8:
        if x.shape[-1] != 3 or x.ndim < 3:
            raise ValueError(f"uint8 images must be (..., H, W, 3), got shape {tuple(x.shape)}")
        x = x.reshape(-1, *x.shape[-3:]).permute(0, 3, 1, 2)
        # contiguous NCHW: a permuted (channels-last) input sends convs down a slower path
        return x.float().div_(255.0).contiguous()
    if not x.is_floating_point():
        raise TypeError(
            f"images must be uint8 (..., H, W, 3) or float (..., 3, H, W), got {x.dtype}"
        )
    if x.shape[-3] != 3 or x.ndim < 3:
        raise ValueError(f"float images must be (..., 3, H, W), got shape {tuple(x.shape)}")
    return x.reshape(-1, *x.shape[-3:]).float().contiguous()


class BetaVAE(nn.Module):
    """beta-VAE of Appendix A.1 for square RGB images of side ``image_size`` (a multiple of 32)."""

    def __init__(self, image_size: int = 64, latent_dim: int = 16):
        super().__init__()
        if image_size % 2**N_CONV or image_size < 2**N_CONV:
            raise ValueError(f"image_size must be a positive multiple of 32, got {image_size}")
        if latent_dim < 1:
            raise ValueError(f"latent_dim must be >= 1, got {latent_dim}")
        self.image_size = int(image_size)
        self.latent_dim = int(latent_dim)
        self.feat_side = image_size // 2**N_CONV
        feat = ENC_CHANNELS[-1] * self.feat_side**2

        enc: list[nn.Module] = []
        c_in = 3
        for c in ENC_CHANNELS:
            enc += [nn.Conv2d(c_in, c, 4, stride=2, padding=1), nn.ReLU(), nn.BatchNorm2d(c)]
            c_in = c
        self.encoder = nn.Sequential(*enc, nn.Flatten())
        self.fc_mu = nn.Sequential(nn.Linear(feat, latent_dim), nn.BatchNorm1d(latent_dim))
        self.fc_logstd = nn.Sequential(nn.Linear(feat, latent_dim), nn.BatchNorm1d(latent_dim))

        self.fc_dec = nn.Sequential(nn.Linear(latent_dim, feat), nn.ReLU())
        dec: list[nn.Module] = []
        chans = (*ENC_CHANNELS[::-1], 3)  # 256, 128, 64, 32, 6, 3
        for i in range(N_CONV):
            dec.append(nn.ConvTranspose2d(chans[i], chans[i + 1], 4, stride=2, padding=1))
            if i < N_CONV - 1:
                dec += [nn.ReLU(), nn.BatchNorm2d(chans[i + 1])]
        self.decoder = nn.Sequential(*dec)

    # -- encoder -----------------------------------------------------------------------------
    def _check_size(self, x: torch.Tensor) -> None:
        if x.shape[-2:] != (self.image_size, self.image_size):
            raise ValueError(
                f"image_size mismatch: this VAE takes {self.image_size}x{self.image_size} images, "
                f"got {tuple(x.shape[-2:])}"
            )

    def encode(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, log_std), each (B, latent_dim); ``images`` as :func:`to_float_image` takes."""
        x = to_float_image(images)
        self._check_size(x)
        h = self.encoder(x)
        return torch.tanh(self.fc_mu(h)), self.fc_logstd(h)

    # -- decoder -----------------------------------------------------------------------------
    def decode_logits(self, z: torch.Tensor) -> torch.Tensor:
        h = self.fc_dec(z).view(-1, ENC_CHANNELS[-1], self.feat_side, self.feat_side)
        return self.decoder(h)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """Images in [0, 1], float (B, 3, H, W)."""
        return torch.sigmoid(self.decode_logits(z))

    def forward(self, images: torch.Tensor, sample: bool = True):
        """(logits, mu, log_std, z): z = mu + exp(log_std) * eps when ``sample`` else mu."""
        mu, log_std = self.encode(images)
        z = mu + torch.randn_like(mu) * log_std.exp() if sample else mu
        return self.decode_logits(z), mu, log_std, z


def kl_per_dim(mu: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, sigma^2) || N(0, 1)) per element: 1/2 (mu^2 + sigma^2 - 1) - log sigma."""
    return 0.5 * (mu.square() + torch.exp(2.0 * log_std) - 1.0) - log_std


WEIGHT_KINDS = ("none", "background", "saturation", "saturation_shadow")


def background_image(images: torch.Tensor, max_images: int = 2000) -> torch.Tensor:
    """Per-pixel, per-channel median of (up to ``max_images``, evenly spaced) images: float
    (3, H, W) in [0, 1]. With a fixed camera this is the empty floor (objects move, so a pixel
    shows the floor in most images)."""
    x = torch.as_tensor(images)
    if len(x) > max_images:
        x = x[torch.linspace(0, len(x) - 1, max_images).long()]
    return to_float_image(x).median(0).values


def pixel_weights(
    images: torch.Tensor,
    kind: str = "none",
    scale: float = 0.0,
    threshold: float = 0.1,
    background: torch.Tensor | None = None,
) -> torch.Tensor | None:
    """Per-pixel reconstruction weights (B, 1, H, W) for ``images`` (see module doc), or None for
    kind "none" or scale 0 (the plain loss)."""
    if kind not in WEIGHT_KINDS:
        raise ValueError(f"recon weight kind must be one of {WEIGHT_KINDS}, got {kind!r}")
    if scale < 0:
        raise ValueError(f"recon weight scale must be >= 0, got {scale}")
    if kind == "none" or scale == 0:
        return None
    x = to_float_image(images)
    if kind in ("background", "saturation_shadow") and background is None:
        raise ValueError(f"recon weight kind {kind!r} needs a background image")
    if kind == "background":
        fg = (x - background.to(x.device)).abs().amax(1, keepdim=True) > threshold
    else:
        fg = (x.amax(1, keepdim=True) - x.amin(1, keepdim=True)) > threshold
    if kind == "saturation_shadow":
        fg |= (background.to(x.device) - x).mean(1, keepdim=True) > threshold / 2
    return 1.0 + scale * fg.to(x.dtype)


def vae_loss(
    model: BetaVAE,
    images: torch.Tensor,
    beta: float,
    sample: bool = True,
    weight: torch.Tensor | None = None,
    free_bits: float = 0.0,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """(loss, parts): loss = mean_batch[ sum_pixels w BCE ] + beta * KL (see module doc).

    ``weight``: per-pixel weights broadcastable to (B, 3, H, W) (:func:`pixel_weights`); None is
    w = 1. ``free_bits``: lambda of the free-bits KL (0: the plain KL). ``parts["recon"]`` is the
    weighted term that is optimised, ``parts["kl"]`` the plain KL (both means per image),
    ``parts["mu"]`` the latent mean (B, d), with its graph (for an auxiliary loss on it).
    """
    x = to_float_image(images)
    logits, mu, log_std, _ = model(x, sample=sample)
    bce = F.binary_cross_entropy_with_logits(logits, x, reduction="none")
    if weight is not None:
        bce = bce * weight
    recon = bce.flatten(1).sum(1).mean()
    kl_d = kl_per_dim(mu, log_std).mean(0)
    kl = kl_d.sum()
    kl_term = kl_d.clamp_min(free_bits).sum() if free_bits > 0 else kl
    loss = recon + beta * kl_term
    return loss, {"recon": recon.detach(), "kl": kl.detach(), "mu": mu}


@dataclass
class BetaSchedule:
    """beta(step) for KL annealing (Bowman et al. 2015); see the module docstring."""

    beta_max: float = 1.0
    anneal_steps: int = 2000
    kind: str = "linear"
    n_cycles: int = 4
    ratio: float = 0.5

    def __post_init__(self):
        if self.kind not in ("linear", "sigmoid", "cyclical", "constant"):
            raise ValueError(
                f"beta schedule kind must be linear|sigmoid|cyclical|constant, got {self.kind!r}"
            )
        if self.beta_max < 0:
            raise ValueError(f"beta_max must be >= 0, got {self.beta_max}")

    def __call__(self, step: int) -> float:
        b, T = float(self.beta_max), max(int(self.anneal_steps), 0)
        if self.kind == "constant" or T == 0 or step >= T:
            return b
        t = step / T
        if self.kind == "linear":
            return b * t
        if self.kind == "sigmoid":
            return b / (1.0 + math.exp(-10.0 * (t - 0.5)))
        period = T / max(self.n_cycles, 1)
        phase = (step % period) / period
        return b * min(1.0, phase / self.ratio)


# -- checkpoints -------------------------------------------------------------------------------
def _plain(obj: Any, where: str = "meta") -> Any:
    """Metadata as plain python (dict/list/str/number/bool/None) so weights_only loading works."""
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, (np.generic,)):
        return obj.item()
    if isinstance(obj, (np.ndarray, torch.Tensor)):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, dict):
        return {str(k): _plain(v, f"{where}[{k!r}]") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"{where}: checkpoint metadata must be plain data, got {type(obj).__name__}")


def save_vae(path: str | os.PathLike, model: BetaVAE, meta: dict | None = None) -> Path:
    """Write weights + architecture + ``meta`` (e.g. {"camera": {...}, "env": {...}, "train": {...}}).

    The file is written to ``path.tmp`` and renamed, so a crash never leaves half a checkpoint
    under the final name. Returns the path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CKPT_FORMAT,
        "version": CKPT_VERSION,
        "image_size": model.image_size,
        "latent_dim": model.latent_dim,
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "meta": _plain(meta or {}),
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)
    return path


def load_vae(
    path: str | os.PathLike,
    expect_image_size: int | None = None,
    expect_latent_dim: int | None = None,
    map_location: str | torch.device = "cpu",
) -> tuple[BetaVAE, dict]:
    """(model in eval mode, meta). Raises :class:`CheckpointError` (a ValueError) when the file is
    missing, corrupt or truncated, not an rmpl VAE checkpoint, or made for another
    ``image_size`` / ``latent_dim`` than the expected ones."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"VAE checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except (RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, OSError) as e:
        raise CheckpointError(
            f"VAE checkpoint {path} is corrupt or truncated ({type(e).__name__}: {e}); "
            "delete it and pretrain again"
        ) from e
    if not isinstance(payload, dict) or payload.get("format") != CKPT_FORMAT:
        raise CheckpointError(f"{path} is not an rmpl beta-VAE checkpoint")
    if payload.get("version") != CKPT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {payload.get('version')} != supported {CKPT_VERSION}"
        )
    size, dim = int(payload["image_size"]), int(payload["latent_dim"])
    if expect_image_size is not None and size != int(expect_image_size):
        raise CheckpointError(
            f"{path}: image_size mismatch: checkpoint was trained on {size}x{size} images, "
            f"but {expect_image_size}x{expect_image_size} were requested"
        )
    if expect_latent_dim is not None and dim != int(expect_latent_dim):
        raise CheckpointError(
            f"{path}: latent_dim mismatch: checkpoint has latent_dim={dim}, "
            f"but latent_dim={expect_latent_dim} was requested"
        )
    model = BetaVAE(image_size=size, latent_dim=dim)
    try:
        model.load_state_dict(payload["state_dict"])
    except (RuntimeError, KeyError) as e:
        raise CheckpointError(f"{path}: weights do not fit the architecture ({e})") from e
    model.to(map_location).eval()
    return model, payload.get("meta", {})
