"""``python -m rmpl.studies.readout_sets VAE_DIR [--mlp-steps 15000] [--cnn-epochs 10]
[--train-scenes 1.0]``: how close to the obstacle *set* can positions read from a VAE's latent,
from its encoder, or from the image itself get, and how does that change with the number of
training scenes?

The clearance policies (``obs.obstacle_features=clearance``) read the arm's distance to spheres
at the readout's positions, a minimum over the set, so what matters is the set error, not which
slot holds which obstacle. For a prediction ``P = {p_k}`` (K slots) and the present obstacles
``O = {o_i}`` of an image::

    miss_i    = min_k ||o_i - p_k||     an obstacle no slot is near (the clearance misses it)
    phantom_k = min_i ||p_k - o_i||     a slot no obstacle is near (the clearance avoids air)

and the set loss (a squared Chamfer distance) is ``mean_i miss_i^2 + mean_k phantom_k^2``.

Four maps, each fitted on the 80/20 split by scene that :func:`rmpl.vision.readout.fit_readout`
scores on, scored on the held-out scenes, per obstacle count:

    padded linear   ridge on [z, 1] to the ordered padded labels: ``eval.readout=padded``'s
                    readout (refitted on the training scenes)
    set mlp z       z -> 256 -> 256 -> 3K (ReLU), trained on the set loss
    set mlp enc     the same on the frozen encoder's last features (before ``fc_mu``) and z
    set cnn image   the encoder's conv architecture, trained from scratch on the pixels with the
                    set loss (+ 256 -> 3K): what the 64 px image holds without the VAE's bottleneck

If the CNN places the obstacles much better than every map of z, the lever for B with images is
the encoder, not the readout. Prints a table (cm: miss rms, miss 90th percentile, phantom rms).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from torch import nn

from rmpl.vision.set_perception import SetHead, fit_set, set_errors, summarise


def mlp_trunk(x: torch.Tensor, train: torch.Tensor) -> tuple[nn.Module, torch.Tensor]:
    """(Linear-ReLU trunk of width 256, the standardised inputs) for features ``x`` (N, F)."""
    mu, sd = x[train].mean(0), x[train].std(0).clamp_min(1e-6)
    trunk = nn.Sequential(nn.Linear(x.shape[1], 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU())
    return trunk, ((x - mu) / sd).float()


@torch.no_grad()
def encoder_features(vae, pixels: torch.Tensor, batch_size: int = 500) -> torch.Tensor:
    """The frozen encoder's flattened last features (N, C h w), the VAE in eval mode."""
    from rmpl.vision.vae import to_float_image

    vae.eval()
    return torch.cat(
        [
            vae.encoder(to_float_image(pixels[i : i + batch_size]))
            for i in range(0, len(pixels), batch_size)
        ]
    )


def compare(
    z, feats, pixels, obstacles, mask, held, *, mlp_steps: int, cnn_epochs: int, image_size: int,
    train: torch.Tensor | None = None,
):  # fmt: skip
    """{model: summarise(...) on the held-out rows} for the four maps of the module docstring,
    fitted on the ``train`` rows (default: every row not held out)."""
    from rmpl.vision.probe import ridge_fit, ridge_predict
    from rmpl.vision.readout import padded_labels
    from rmpl.vision.vae import BetaVAE, to_float_image

    obstacles = obstacles.float()
    train = ~held if train is None else train & ~held
    slots = obstacles.shape[1]
    mean, std = obstacles[mask].mean(0), obstacles[mask].std(0)
    out = {}
    lab = padded_labels(obstacles, mask, "ordered").flatten(1)
    w = ridge_fit(z[train], lab[train])
    out["padded linear (z)"] = ridge_predict(w, z).float().view(-1, slots, 3)
    for name, x in (("set mlp (z)", z), ("set mlp (encoder + z)", torch.cat([feats, z], 1))):
        if mlp_steps > 0:
            trunk, u = mlp_trunk(x.double(), train)
            net = SetHead(trunk, 256, slots, mean, std)
            out[name] = fit_set(
                net, lambda b, u=u: u[b], obstacles, mask, train, mlp_steps, desc=name
            )
    if cnn_epochs > 0:
        with torch.random.fork_rng():
            torch.manual_seed(0)
            fresh = BetaVAE(image_size, 1)  # the architecture only: fresh weights
            net = SetHead(fresh.encoder, fresh.fc_mu[0].in_features, slots, mean, std)
        steps = cnn_epochs * int(train.sum()) // 128
        out["set cnn (image)"] = fit_set(
            net, lambda b: to_float_image(pixels[b]), obstacles, mask, train, steps, 128,
            desc="set cnn (image)",
        )  # fmt: skip
    return {k: summarise(*set_errors(p, obstacles, mask), mask, held) for k, p in out.items()}


def kept_scenes(
    groups: torch.Tensor, rows: torch.Tensor, fraction: float, seed: int = 0
) -> torch.Tensor:
    """The ``rows`` whose scene (``groups``) is in a random ``fraction`` of those rows' scenes
    (at least one scene; every row for ``fraction=1``)."""
    scenes = torch.unique(groups[rows])
    if fraction >= 1:
        return rows.clone()
    g = torch.Generator().manual_seed(seed)
    keep = scenes[torch.randperm(len(scenes), generator=g)[: max(1, round(fraction * len(scenes)))]]
    return rows & torch.isin(groups, keep)


def main(argv: list[str] | None = None) -> None:
    from rmpl.vision.probe import encode_dataset
    from rmpl.vision.readout import held_out_scenes, vae_and_collection
    from rmpl.vision.train_vae import scene_ids

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("vae_dir", type=Path)
    p.add_argument("--mlp-steps", type=int, default=15000, help="set-MLP updates (0: none)")
    p.add_argument("--cnn-epochs", type=int, default=10, help="set-CNN epochs (0: none)")
    p.add_argument("--images", type=int, default=None, help="the collection's first N images")
    p.add_argument(
        "--train-scenes", type=float, default=1.0,
        help="fit on this fraction of the training scenes (a random subset), the held-out "
        "scenes unchanged: how the set error falls with the number of scenes",
    )  # fmt: skip
    a = p.parse_args(argv)
    if not 0 < a.train_scenes <= 1:
        print(f"error: --train-scenes must be in (0, 1], got {a.train_scenes}", file=sys.stderr)
        raise SystemExit(2)
    for flag, v in (("--mlp-steps", a.mlp_steps), ("--cnn-epochs", a.cnn_epochs)):
        if v < 0:
            print(f"error: {flag} must be >= 0, got {v}", file=sys.stderr)
            raise SystemExit(2)
    vae, data, data_dir = vae_and_collection(a.vae_dir)
    n = len(data["goal_pos"]) if a.images is None else min(a.images, len(data["goal_pos"]))
    pixels = data["pixels"][:n].clone()
    mask = data["obstacle_mask"][:n].bool()
    keep = mask.any(1)
    pixels, mask = pixels[keep], mask[keep]
    obstacles = data["obstacles_pos"][:n][keep].float()
    groups = scene_ids(data["goal_pos"][:n][keep])
    held = held_out_scenes(groups)  # fit_readout's split
    train = kept_scenes(groups, ~held, a.train_scenes)
    z, _ = encode_dataset(vae, pixels)
    feats = encoder_features(vae, pixels)
    res = compare(
        z.double(), feats.double(), pixels, obstacles, mask, held,
        mlp_steps=a.mlp_steps, cnn_epochs=a.cnn_epochs, image_size=vae.image_size, train=train,
    )  # fmt: skip
    print(f"{a.vae_dir} on {data_dir}: {len(z)} images, {int(held.sum())} on held-out scenes, "
          f"fitted on {int(train.sum())} images of {len(set(groups[train].tolist()))} scenes")  # fmt: skip
    print("set errors on the held-out scenes, cm: miss rms / miss p90 / phantom rms")
    counts = sorted(next(iter(res.values())))
    print(f"{'map':<24}" + "".join(f"{f'{c} obstacle(s)':>22}" for c in counts))
    for name, per in res.items():
        print(
            f"{name:<24}"
            + "".join(f"{' / '.join(f'{v:.1f}' for v in per[c][:3]):>22}" for c in counts)
        )


if __name__ == "__main__":
    main()
