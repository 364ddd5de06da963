"""How much of the scene the latent holds: held-out linear probes, KL per dimension, recon error.

Linear probe (ridge regression, closed form, on the latent means mu = E[z|o])
    Z1 = [Z, 1] (n, d+1);  W = (Z1^T Z1 + lam * D)^-1 Z1^T Y,  D = diag(1, .., 1, 0)
    (the intercept is not penalised). Fit on the VAE's training split, scored on its held-out
    split only (images the VAE never trained on):
    R^2_k = 1 - sum_i (y_ik - yhat_ik)^2 / sum_i (y_ik - mean_i y_ik)^2   per output k,
    where the mean is the held-out targets' own mean, so predicting a constant scores <= 0.
Obstacle positions come with a mask (N, 3): slot s is probed only on images where it exists.
``r2/obstacle_single`` probes the one obstacle of the single-obstacle images (fit and scored on
those only): the issue's target (R^2 >= 0.9), free of which slot holds which of several objects;
``r2/obstacle_single_size`` the same obstacle's half extents (mean over the three), when the
dataset records them.
``r2_mlp/*``: the same held-out R^2 through a small MLP probe (:func:`mlp_probe`), for what z
holds nonlinearly (the target stays the linear one).

KL per latent dimension (nats, held-out mean): KL_j = 1/2 (mu_j^2 + sigma_j^2 - 1) - log sigma_j;
a dimension is "active" when its KL exceeds ``active_kl`` (0.05 nats by default).
"""

from __future__ import annotations

import torch

from rmpl.vision.vae import BetaVAE, kl_per_dim, to_float_image


@torch.no_grad()
def encode_dataset(
    model: BetaVAE, images: torch.Tensor, batch_size: int = 512
) -> tuple[torch.Tensor, torch.Tensor]:
    """(mu, log_std) of all images, model in eval mode, (N, d) each."""
    model.eval()
    mus, lss = [], []
    dev = next(model.parameters()).device
    for i in range(0, len(images), batch_size):
        mu, ls = model.encode(images[i : i + batch_size].to(dev))
        mus.append(mu.cpu())
        lss.append(ls.cpu())
    return torch.cat(mus), torch.cat(lss)


def ridge_fit(z: torch.Tensor, y: torch.Tensor, lam: float = 1e-3) -> torch.Tensor:
    """W (d+1, k) minimising |[z,1] W - y|^2 + lam |W[:-1]|^2 (float64 normal equations)."""
    z1 = torch.cat([z.double(), torch.ones(len(z), 1, dtype=torch.float64)], 1)
    reg = torch.eye(z1.shape[1], dtype=torch.float64) * lam
    reg[-1, -1] = 0.0
    return torch.linalg.solve(z1.T @ z1 + reg, z1.T @ y.double())


def ridge_predict(w: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    return z.double() @ w[:-1] + w[-1]


def r2_score(y: torch.Tensor, yhat: torch.Tensor) -> torch.Tensor:
    """Per-column coefficient of determination, (k,)."""
    y, yhat = y.double(), yhat.double()
    ss_res = (y - yhat).square().sum(0)
    ss_tot = (y - y.mean(0)).square().sum(0)
    return 1.0 - ss_res / ss_tot.clamp_min(1e-12)


def linear_probe(
    z_train: torch.Tensor,
    y_train: torch.Tensor,
    z_test: torch.Tensor,
    y_test: torch.Tensor,
    lam: float = 1e-3,
) -> torch.Tensor:
    """Held-out R^2 per target column of a ridge probe fit on (z_train, y_train)."""
    w = ridge_fit(z_train, y_train, lam)
    return r2_score(y_test, ridge_predict(w, z_test))


def mlp_probe(
    z_train: torch.Tensor,
    y_train: torch.Tensor,
    z_test: torch.Tensor,
    y_test: torch.Tensor,
    *,
    hidden: int = 128,
    steps: int = 3000,
    batch_size: int = 256,
    lr: float = 3e-3,
    seed: int = 0,
) -> torch.Tensor:
    """Held-out R^2 per target column of a small nonlinear probe (2 x ``hidden`` ReLU MLP).

    Inputs and targets are standardised with the training split's statistics; Adam on the mean
    squared error for ``steps`` minibatch steps. Where it beats the linear probe, z holds the
    quantity but not linearly (the policy is an MLP too, so this is what it can read)."""
    g = torch.Generator().manual_seed(seed)
    zm, zs = z_train.mean(0), z_train.std(0).clamp_min(1e-6)
    ym, ys = y_train.mean(0), y_train.std(0).clamp_min(1e-6)
    x, y = (z_train - zm) / zs, (y_train - ym) / ys
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        net = torch.nn.Sequential(
            torch.nn.Linear(x.shape[1], hidden), torch.nn.ReLU(),
            torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
            torch.nn.Linear(hidden, y.shape[1]),
        )  # fmt: skip
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    for _ in range(steps):
        i = torch.randint(len(x), (min(batch_size, len(x)),), generator=g)
        loss = (net(x[i]) - y[i]).square().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
    with torch.no_grad():
        pred = net((z_test - zm) / zs) * ys + ym
    return r2_score(y_test, pred)


def probe_vae(
    model: BetaVAE,
    dataset,
    train_idx: torch.Tensor,
    val_idx: torch.Tensor,
    *,
    lam: float = 1e-3,
    active_kl: float = 0.05,
    min_samples: int = 10,
    mlp: bool = True,
) -> dict:
    """Metrics of a trained VAE on a dataset (TensorDict / dict with "pixels" and labels).

    ``train_idx`` / ``val_idx``: the VAE's split (``history`` of :func:`train_vae`); the probe
    is fit on train and scored on val. Labels used when present: "goal_pos" (N, 3) and
    "obstacles_pos" (N, M, 3) with "obstacle_mask" (N, M). Returns plain floats / lists:
    ``r2/goal_pos`` (mean over xyz) and ``r2/goal_pos/{x,y,z}``, ``r2/obstacles_pos`` (mean
    over the slots that have >= ``min_samples`` held-out images) and
    ``r2/obstacles_pos/{s}`` per slot, ``r2/obstacle_single`` (and ``/{x,y,z}``: the obstacle
    of the images with exactly one, when >= ``min_samples`` held-out ones), ``kl_per_dim`` (held-out mean, nats), ``kl_total``,
    ``active_dims``, ``recon_bce`` (per image, summed over pixels), ``recon_mse`` (per pixel
    in [0, 1] units), ``n_train``, ``n_val``; ``r2_train/goal_pos`` and
    ``r2_train/obstacle_single``: the same linear probes scored on the images they were fit on
    (their gap to the held-out values measures how much the encoder overfits its training
    scenes); with ``mlp``, also ``r2_mlp/goal_pos`` and ``r2_mlp/obstacle_single``: the same
    targets through :func:`mlp_probe` (nonlinear).
    """
    train_idx = torch.as_tensor(train_idx, dtype=torch.long)
    val_idx = torch.as_tensor(val_idx, dtype=torch.long)
    overlap = set(train_idx.tolist()) & set(val_idx.tolist())
    if overlap:
        raise ValueError(f"train and val splits share {len(overlap)} images")
    pixels = dataset["pixels"]
    mu_tr, _ = encode_dataset(model, pixels[train_idx])
    mu_va, ls_va = encode_dataset(model, pixels[val_idx])
    out: dict = {"n_train": len(train_idx), "n_val": len(val_idx)}

    keys = dataset.keys() if hasattr(dataset, "keys") else ()
    if "goal_pos" in keys:
        g = dataset["goal_pos"].float()
        r2 = linear_probe(mu_tr, g[train_idx], mu_va, g[val_idx], lam)
        out["r2/goal_pos"] = float(r2.mean())
        out["r2_train/goal_pos"] = float(
            linear_probe(mu_tr, g[train_idx], mu_tr, g[train_idx], lam).mean()
        )
        for ax, v in zip("xyz", r2.tolist()):
            out[f"r2/goal_pos/{ax}"] = v
        if mlp:
            out["r2_mlp/goal_pos"] = float(mlp_probe(mu_tr, g[train_idx], mu_va, g[val_idx]).mean())
    if "obstacles_pos" in keys:
        obs = dataset["obstacles_pos"].float()
        mask = (
            dataset["obstacle_mask"].bool()
            if "obstacle_mask" in keys
            else torch.ones(obs.shape[:2], dtype=torch.bool)
        )
        slots = []
        for s in range(obs.shape[1]):
            mtr, mva = mask[train_idx, s], mask[val_idx, s]
            if (
                int(mtr.sum()) < max(min_samples, mu_tr.shape[1] + 2)
                or int(mva.sum()) < min_samples
            ):
                continue
            r2 = linear_probe(
                mu_tr[mtr], obs[train_idx, s][mtr], mu_va[mva], obs[val_idx, s][mva], lam
            )
            out[f"r2/obstacles_pos/{s}"] = float(r2.mean())
            for ax, v in zip("xyz", r2.tolist()):
                out[f"r2/obstacles_pos/{s}/{ax}"] = v
            slots.append(float(r2.mean()))
        if slots:
            out["r2/obstacles_pos"] = sum(slots) / len(slots)
        one = mask.sum(1) == 1
        mtr, mva = one[train_idx], one[val_idx]
        if int(mtr.sum()) >= max(min_samples, mu_tr.shape[1] + 2) and int(mva.sum()) >= min_samples:
            pos = (obs * mask[..., None]).sum(1)  # the one present obstacle
            r2 = linear_probe(mu_tr[mtr], pos[train_idx][mtr], mu_va[mva], pos[val_idx][mva], lam)
            out["r2/obstacle_single"] = float(r2.mean())
            fit = linear_probe(
                mu_tr[mtr], pos[train_idx][mtr], mu_tr[mtr], pos[train_idx][mtr], lam
            )
            out["r2_train/obstacle_single"] = float(fit.mean())
            for ax, v in zip("xyz", r2.tolist()):
                out[f"r2/obstacle_single/{ax}"] = v
            if "obstacles_size" in keys:  # its half extents (what the position head never sees)
                size = (dataset["obstacles_size"].float() * mask[..., None]).sum(1)
                r2 = linear_probe(
                    mu_tr[mtr], size[train_idx][mtr], mu_va[mva], size[val_idx][mva], lam
                )
                out["r2/obstacle_single_size"] = float(r2.mean())
            if mlp:
                r2m = mlp_probe(mu_tr[mtr], pos[train_idx][mtr], mu_va[mva], pos[val_idx][mva])
                out["r2_mlp/obstacle_single"] = float(r2m.mean())

    kl = kl_per_dim(mu_va, ls_va).mean(0)
    out["kl_per_dim"] = kl.tolist()
    out["kl_total"] = float(kl.sum())
    out["active_dims"] = int((kl > active_kl).sum())
    out.update(reconstruction_error(model, pixels[val_idx]))
    return out


@torch.no_grad()
def reconstruction_error(model: BetaVAE, images: torch.Tensor, batch_size: int = 512) -> dict:
    """Held-out reconstruction from z = mu: BCE per image (summed over pixels), MSE per pixel."""
    model.eval()
    dev = next(model.parameters()).device
    bce = mse = 0.0
    for i in range(0, len(images), batch_size):
        x = to_float_image(images[i : i + batch_size].to(dev))
        mu, _ = model.encode(x)
        logits = model.decode_logits(mu)
        bce += float(
            torch.nn.functional.binary_cross_entropy_with_logits(logits, x, reduction="sum")
        )
        mse += float((torch.sigmoid(logits) - x).square().sum())
    n = len(images)
    return {"recon_bce": bce / n, "recon_mse": mse / (n * images[0].numel())}


def camera_features(pos: torch.Tensor, radius: torch.Tensor, cam_pos, cam_target) -> torch.Tensor:
    """What a perfect reader of one pinhole image gets about a blob of ``radius`` at ``pos``:

        d = pos - c;  (x_c, y_c, z_c) = (d . right, d . up, d . forward)
        features = [x_c / z_c, y_c / z_c, radius / z_c]      (image position, apparent size)

    (N, 3) each. Depth z_c itself is not in it: from one view it only shows through the
    apparent size, which an object of unknown size leaves ambiguous."""
    c = torch.as_tensor(cam_pos, dtype=torch.float64)
    f = torch.as_tensor(cam_target, dtype=torch.float64) - c
    f = f / f.norm()
    right = torch.linalg.cross(f, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64))
    right = right / right.norm()
    up = torch.linalg.cross(right, f)
    d = pos.double() - c
    zc = d @ f
    return torch.stack([(d @ right) / zc, (d @ up) / zc, radius.double() / zc], -1).float()


def view_features(dataset, train_idx, val_idx, cam_pos, cam_target, goal_radius: float) -> dict:
    """What the objects' own pixels determine: :func:`mlp_probe` R^2 of the goal position and of
    the single obstacle's position from their exact :func:`camera_features` (the obstacle's
    radius is the mean of its half extents; plus its shape one-hot), on the same split.

    For the goal (one fixed size) this is an upper bound on what any encoder of one image can
    give. For the obstacle (random size) it is not: its depth along the view ray is ambiguous
    in its own pixels, and a latent can exceed this number only through the scene's layout
    (obstacles are placed near the start-goal segment, and the arm and goal are visible).
    ``view/obstacle_single_with_depth`` adds the true distance to the camera (what a second
    view or a depth image would give), a check that the features are otherwise complete.
    ``view/obstacle_single_with_shadow`` adds instead the image position of the obstacle centre's
    shadow (``p - p_z d / d_z`` for the sun's direction ``d``, ``env.shadows=true``): what the
    obstacle's shadow on the floor adds to its own pixels."""
    out = {}
    tr, va = torch.as_tensor(train_idx), torch.as_tensor(val_idx)
    g = dataset["goal_pos"].float()
    fg = camera_features(g, torch.full((len(g),), goal_radius), cam_pos, cam_target)
    out["view/goal_pos"] = float(mlp_probe(fg[tr], g[tr], fg[va], g[va]).mean())
    mask = dataset["obstacle_mask"].bool()
    one = mask.sum(1) == 1
    pos = (dataset["obstacles_pos"].float() * mask[..., None]).sum(1)
    rad = (dataset["obstacles_size"].float() * mask[..., None]).sum(1).mean(-1)
    shape = (dataset["obstacles_shape"] * mask).sum(1)
    fo = torch.cat([camera_features(pos, rad, cam_pos, cam_target),
                    torch.nn.functional.one_hot(shape.clamp(0, 2), 3).float()], -1)  # fmt: skip
    mtr, mva = tr[one[tr]], va[one[va]]
    out["view/obstacle_single"] = float(mlp_probe(fo[mtr], pos[mtr], fo[mva], pos[mva]).mean())
    c = torch.as_tensor(cam_pos, dtype=torch.float32)
    depth = (pos - c).norm(dim=-1, keepdim=True)
    fd = torch.cat([fo, depth], -1)
    out["view/obstacle_single_with_depth"] = float(
        mlp_probe(fd[mtr], pos[mtr], fd[mva], pos[mva]).mean()
    )
    from rmpl.env.scene import Arena

    sun = torch.tensor(Arena.SUN_DIR, dtype=torch.float32)
    shadow = pos - pos[:, 2:3] * sun / sun[2]
    fs = torch.cat([fo, camera_features(shadow, rad, cam_pos, cam_target)[:, :2]], -1)
    out["view/obstacle_single_with_shadow"] = float(
        mlp_probe(fs[mtr], pos[mtr], fs[mva], pos[mva]).mean()
    )
    return out


def reprobe(vae_dir, *, val_fraction: float = 0.1) -> dict:
    """Probe a cached VAE (``outputs/vae/<key>/``: ``vae.pt``, ``metrics.json``) again on its own
    dataset and held-out scenes (the split ``rmpl.pretrain`` drew: seed from its settings), and
    merge the result into its ``metrics.json``. For probes added after a VAE was trained."""
    import json
    from pathlib import Path

    from rmpl.vision.dataset import load_dataset
    from rmpl.vision.train_vae import scene_ids, split_indices
    from rmpl.vision.vae import load_vae

    vae_dir = Path(vae_dir)
    model, meta = load_vae(vae_dir / "vae.pt")
    path = vae_dir / "metrics.json"
    old = json.loads(path.read_text()) if path.is_file() else {}
    settings = meta.get("settings", old.get("settings", {}))
    if settings.get("split") != "scene":
        raise ValueError(f"{vae_dir} was trained on an image-level split; pretrain it again")
    data = load_dataset(old["dataset"])
    groups = scene_ids(data["goal_pos"])
    tr, va = split_indices(len(groups), val_fraction, int(settings.get("seed", 0)), groups)
    new = probe_vae(model, data, tr, va)
    if "obstacles_size" in data.keys():
        from rmpl.env.scene import Arena, GoalMarker

        cam = settings.get("camera", {})
        new.update(view_features(
            data, tr, va, cam.get("pos", Arena.FRONT_CAM_POS),
            cam.get("target", Arena.FRONT_CAM_TARGET), goal_radius=GoalMarker.RADIUS,
        ))  # fmt: skip
    path.write_text(json.dumps({**old, **new}, indent=2, default=float))
    return new


def main(argv: list[str] | None = None) -> None:
    """``python -m rmpl.vision.probe outputs/vae/<key> [...]``: :func:`reprobe` each, one line each."""
    import argparse

    p = argparse.ArgumentParser(description=reprobe.__doc__.split("\n")[0])
    p.add_argument("vae_dirs", nargs="+")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    for d in args.vae_dirs:
        m = reprobe(d)
        print(
            f"{d}: linear R^2 goal {m.get('r2/goal_pos', float('nan')):.3f} obstacle(single) "
            f"{m.get('r2/obstacle_single', float('nan')):.3f} (on the training scenes "
            f"{m.get('r2_train/goal_pos', float('nan')):.3f} / "
            f"{m.get('r2_train/obstacle_single', float('nan')):.3f}) | MLP R^2 goal "
            f"{m.get('r2_mlp/goal_pos', float('nan')):.3f} obstacle(single) "
            f"{m.get('r2_mlp/obstacle_single', float('nan')):.3f} | from the objects' own pixels: goal "
            f"{m.get('view/goal_pos', float('nan')):.3f} obstacle(single) "
            f"{m.get('view/obstacle_single', float('nan')):.3f} (with depth "
            f"{m.get('view/obstacle_single_with_depth', float('nan')):.3f}, with its shadow "
            f"{m.get('view/obstacle_single_with_shadow', float('nan')):.3f})"
        )


if __name__ == "__main__":
    main()
