"""``python -m rmpl.studies.readout_fits VAE_DIR [--epochs 60]``: would a nonlinear readout of z
place the goal and the obstacle better than the linear one the policies use?

The readout (:mod:`rmpl.vision.readout`) is a ridge regression on ``[z, 1]``. This study fits,
on the same 80/20 split by scene of the VAE's own collection (the split ``fit_readout``
scores on), three maps from the standardised latent mean ``u = (z - mean) / std``:

    linear      y = W^T [u, 1]                                  (ridge, lam 1e-3)
    quadratic   y = W^T [u, u_i u_j (i <= j), 1]                (ridge, lam 1e-1)
    mlp         y = f(u) + mean(y),  f: d -> 256 -> 256 -> 3, ReLU, Adam 1e-3, batch 256

and prints each one's 3-D rms error (cm) on the training and on the held-out scenes, for the
goal (every image) and for the obstacle of the single-obstacle images. A large gap between the
linear and the nonlinear held-out errors would mean that z holds the positions more precisely
than the linear readout gets out of it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from rmpl.vision.probe import ridge_fit, ridge_predict


def quadratic(u: torch.Tensor) -> torch.Tensor:
    """[u, u_i u_j for i <= j]: (N, d) -> (N, d + d (d + 1) / 2)."""
    i, j = torch.triu_indices(u.shape[1], u.shape[1])
    return torch.cat([u, u[:, i] * u[:, j]], 1)


def rms_cm(e: torch.Tensor) -> float:
    return 100 * float(e.square().sum(1).mean().sqrt())


def fit_mlp(u: torch.Tensor, y: torch.Tensor, epochs: int, seed: int = 0):
    """The MLP above, trained on (u, y); returns the predictor."""
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    net = torch.nn.Sequential(
        torch.nn.Linear(u.shape[1], 256), torch.nn.ReLU(),
        torch.nn.Linear(256, 256), torch.nn.ReLU(), torch.nn.Linear(256, y.shape[1]),
    ).double()  # fmt: skip
    opt = torch.optim.Adam(net.parameters(), 1e-3, weight_decay=1e-5)
    ym = y.mean(0)
    for _ in range(epochs):
        perm = torch.randperm(len(u), generator=g)
        for k in range(0, len(u), 256):
            b = perm[k : k + 256]
            loss = (net(u[b]) + ym - y[b]).square().sum(1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    net.eval()
    return lambda x: net(x).detach() + ym


def compare(u: torch.Tensor, y: torch.Tensor, held: torch.Tensor, epochs: int) -> dict:
    """{model: (train rms cm, held-out rms cm)} on rows ~held / held."""
    tr, va = ~held, held
    out = {}
    for name, feats, lam in (("linear", u, 1e-3), ("quadratic", quadratic(u), 1e-1)):
        w = ridge_fit(feats[tr], y[tr], lam)
        out[name] = tuple(rms_cm(y[m] - ridge_predict(w, feats[m])) for m in (tr, va))
    if epochs > 0:
        f = fit_mlp(u[tr], y[tr], epochs)
        out["mlp"] = tuple(rms_cm(y[m] - f(u[m])) for m in (tr, va))
    return out


def main(argv: list[str] | None = None) -> None:
    from rmpl.vision.probe import encode_dataset
    from rmpl.vision.readout import held_out_scenes, vae_and_collection
    from rmpl.vision.train_vae import scene_ids

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("vae_dir", type=Path)
    p.add_argument("--epochs", type=int, default=60, help="MLP epochs (0: no MLP)")
    a = p.parse_args(argv)
    vae, data, _ = vae_and_collection(a.vae_dir)
    z, _ = encode_dataset(vae, data["pixels"])
    z = z.double()
    groups = scene_ids(data["goal_pos"])
    held = held_out_scenes(groups)  # fit_readout's split
    u = (z - z[~held].mean(0)) / z[~held].std(0)
    mask = data["obstacle_mask"].bool()
    single = (mask.sum(1) == 1) & mask[:, 0]
    print(f"{a.vae_dir}: {len(z)} images, {int(held.sum())} on held-out scenes; 3-D rms (cm)")
    for name, y, rows in (
        ("goal", data["goal_pos"].double(), torch.ones(len(z), dtype=torch.bool)),
        ("obstacle (single-obstacle images)", data["obstacles_pos"][:, 0].double(), single),
    ):
        res = compare(u[rows], y[rows], held[rows], a.epochs)
        print(f"  {name}: " + "; ".join(
            f"{m} {tr:.2f} train / {va:.2f} held-out" for m, (tr, va) in res.items()
        ))  # fmt: skip


if __name__ == "__main__":
    main()
