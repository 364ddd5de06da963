"""The goal and the obstacle *set* read off the first image by a CNN: a perception for the
clearance policies with no VAE bottleneck (``obs.deploy.source=set_cnn``; not the paper's).

The clearance policies (``obs.obstacle_features=clearance``) read the arm's distance to spheres
at perceived obstacle positions, a minimum over the set, so what a perception has to get right
is the set, not which slot holds which obstacle. For a prediction ``P = {p_k}`` (K slots) and the
present obstacles ``O = {o_i}`` of an image::

    miss_i    = min_k ||o_i - p_k||     an obstacle no slot is near (the clearance misses it)
    phantom_k = min_i ||p_k - o_i||     a slot no obstacle is near (the clearance avoids air)

    L_set  = mean_i miss_i^2 + mean_k phantom_k^2          (a squared Chamfer distance)
    L      = L_set + ||g_hat - g||^2                         (g: the goal)

The network is the beta-VAE encoder's conv stack (fresh weights) with a 256-unit head to
``3 + 3K`` outputs, de-standardised per axis with the training labels' mean and std, trained by
Adam (cosine decay) on ``L``. The linear readout of z misses by 2.8 / 3.6 / 4.4 cm on 1 / 2 / 3
obstacles, and such a CNN's miss fell with the number of training scenes (4.3 -> 2.8 cm from
611 to 2443 scenes). So the collection here is one image per scene
(:func:`rmpl.vision.collect.collect_brownian` with ``episode_length=1``: the arm at its start
pose), many scenes, and the perception reads the episode's first image once and holds it
(:class:`rmpl.perception.readout.LatentReadoutTransform` with ``hold``): B's and C's obstacles are
static, and the start image is the one the collection shows.

A run deploys it with ``obs.deploy.source=set_cnn`` (``perception=set_cnn``): ``rmpl.eval``
finds it in the cache or makes it, from the training run's env and ``obs.deploy.cnn`` settings
(:func:`perception_for_run`; ``debug=smoke`` makes a tiny one).

``obs.deploy.cnn.init=vae`` (the default) starts the conv stack from the run's VAE encoder instead
of fresh weights (then fine-tuned the same way): a network fitted from scratch on C's two seen
shapes placed them within 1.7 cm and missed the unseen cylinder by 6.3 cm.

Cached under ``outputs/perception/set_cnn_<key>/`` (``model.pt``, ``metrics.json``); the
collection has a key of its own (``data_<key>/``). The held-out set errors per obstacle count
(20% of the scenes, :func:`rmpl.perception.readout.held_out_scenes`) are in ``metrics.json``; the
model kept is the one fitted on the other 80%.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch
from torch import nn

from rmpl.errors import UsageError

FORMAT = "rmpl-set-perception"
ROOT = Path("outputs") / "perception"


def set_loss(pred: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of mean_i miss_i^2 + mean_k phantom_k^2 (differentiable) for ``pred``
    (N, K, 3), ``obstacles`` (N, M, 3) and ``mask`` (N, M); rows need >= 1 obstacle."""
    d2 = (obstacles.to(pred)[:, :, None] - pred[:, None]).square().sum(-1)  # (N, M, K)
    m = mask.to(pred)
    miss = (d2.min(2).values * m).sum(1) / m.sum(1).clamp_min(1)
    phantom = torch.where(mask[:, :, None], d2, torch.inf).min(1).values.mean(1)
    return (miss + phantom).mean()


def slot_distances(pred: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor) -> tuple:
    """pred (N, S, 3), obstacles (N, M, 3) with mask (N, M) -> (slot to nearest present
    obstacle (N, S), present obstacle to nearest slot (N, M), inf where absent): the module
    docstring's ``phantom_k`` and ``miss_i`` (not squared)."""
    d = (pred[:, :, None, :] - obstacles[:, None, :, :]).norm(dim=-1)  # (N, S, M)
    inf = torch.tensor(float("inf"), dtype=d.dtype)
    slot = torch.where(mask[:, None, :], d, inf).min(-1).values
    real = torch.where(mask, d.min(1).values, inf)
    return slot, real


def set_errors(pred: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor):
    """(miss (N, M), phantom (N, K)) of the module docstring for ``pred`` (N, K, 3), ``obstacles``
    (N, M, 3) and ``mask`` (N, M); ``miss`` is inf at absent obstacles. Rows need >= 1
    obstacle."""
    phantom, miss = slot_distances(pred, obstacles.to(pred), mask)
    return miss, phantom


def summarise(miss: torch.Tensor, phantom: torch.Tensor, mask: torch.Tensor, rows: torch.Tensor):
    """{count: (miss rms cm, miss p90 cm, phantom rms cm, images)} over ``rows``."""
    n_ob = mask.sum(1)
    out = {}
    for c in sorted(set(n_ob[rows].tolist())):
        r = rows & (n_ob == c)
        m = miss[r][mask[r]]
        out[int(c)] = (
            100 * float(m.square().mean().sqrt()),
            100 * float(m.quantile(0.9)),
            100 * float(phantom[r].square().mean().sqrt()),
            int(r.sum()),
        )
    return out


class SetHead(nn.Module):
    """``trunk`` (features, flattened) -> 256 -> ``3 * slots`` positions, de-standardised with the
    training obstacles' mean and std per axis."""

    def __init__(self, trunk: nn.Module, feat: int, slots: int, mean, std):
        super().__init__()
        self.trunk, self.slots = trunk, slots
        self.head = nn.Sequential(nn.Linear(feat, 256), nn.ReLU(), nn.Linear(256, 3 * slots))
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.trunk(x)).view(-1, self.slots, 3) * self.std + self.mean


def fit_set(
    net: nn.Module,
    inputs,
    obstacles: torch.Tensor,
    mask: torch.Tensor,
    train: torch.Tensor,
    steps: int,
    batch_size: int = 256,
    lr: float = 1e-3,
    seed: int = 0,
    desc: str = "fit",
    loss_fn=None,
    progress: bool = True,
) -> torch.Tensor:
    """Adam (cosine decay) on ``loss_fn(net(inputs(b)), b)`` (default: :func:`set_loss` of the
    rows ``b``) over minibatches of the ``train`` rows; ``inputs(idx)`` returns the network's
    input for rows ``idx``. Returns the predictions of every row, the net in eval mode."""
    from tqdm import tqdm

    if loss_fn is None:

        def loss_fn(pred, b):
            return set_loss(pred, obstacles[b], mask[b])

    g = torch.Generator().manual_seed(seed)
    idx = train.nonzero().squeeze(1)
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=1e-5)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(steps, 1))
    net.train()
    bar = tqdm(range(steps), desc=desc, file=sys.stderr, mininterval=5.0,
               disable=not progress or steps < 200)  # fmt: skip
    for _ in bar:
        b = idx[torch.randint(len(idx), (min(batch_size, len(idx)),), generator=g)]
        loss = loss_fn(net(inputs(b)), b)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        bar.set_postfix(rms_cm=f"{100 * loss.item() ** 0.5:.1f}", refresh=False)
    net.eval()
    with torch.no_grad():
        rows = torch.arange(len(obstacles))
        out = [net(inputs(rows[i : i + 512])) for i in range(0, len(rows), 512)]
    if isinstance(out[0], tuple):
        return tuple(torch.cat(parts) for parts in zip(*out))
    return torch.cat(out)


class SetPerception(nn.Module):
    """uint8 images (..., H, W, 3) -> (goal (..., 3), obstacles (..., 3 K)): the module
    docstring's network. Stands where a :class:`rmpl.perception.readout.LatentReadout` stands in
    :class:`rmpl.perception.readout.LatentReadoutTransform` (it reads ``in_key``, not z)."""

    in_key = "pixels"

    def __init__(self, image_size: int, slots: int, mean, std):
        from rmpl.vision.vae import BetaVAE

        super().__init__()
        arch = BetaVAE(image_size, 1)  # the architecture only: fresh weights
        self.image_size, self.slots = int(image_size), int(slots)
        self.trunk = arch.encoder
        feat = arch.fc_mu[0].in_features
        self.head = nn.Sequential(nn.Linear(feat, 256), nn.ReLU(), nn.Linear(256, 3 + 3 * slots))
        # (1 + K, 3): the goal's then the obstacles' label mean and std per axis
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32).reshape(-1, 3))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32).reshape(-1, 3))

    @property
    def num_slots(self) -> int:
        return self.slots

    def positions(self, x: torch.Tensor) -> torch.Tensor:
        """Float images (N, 3, H, W) -> (N, 1 + K, 3): the goal, then the K slots."""
        out = self.head(self.trunk(x)).view(-1, 1 + self.slots, 3)
        return out * self.std + self.mean

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        from rmpl.vision.vae import to_float_image

        batch = images.shape[:-3]
        with torch.no_grad():
            p = self.positions(to_float_image(images))
        return p[:, 0].reshape(*batch, 3), p[:, 1:].reshape(*batch, 3 * self.slots)

    def save(self, path: Path, metrics: dict) -> None:
        tmp = path.with_name(path.name + ".tmp")
        torch.save({"format": FORMAT, "image_size": self.image_size, "slots": self.slots,
                    "state": self.state_dict(), "metrics": metrics}, tmp)  # fmt: skip
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> SetPerception:
        """Raises ValueError (one line) when ``path`` is missing, unreadable or not a perception."""
        try:
            p = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:  # noqa: BLE001 -- any unreadable file is the same one-line error
            raise ValueError(
                f"set perception {path} cannot be read ({type(e).__name__}: {e})"
            ) from None
        if not isinstance(p, dict) or p.get("format") != FORMAT:
            raise ValueError(f"{path} is not a set perception")
        st = p["state"]
        net = cls(p["image_size"], p["slots"], st["mean"], st["std"])
        net.load_state_dict(st)
        return net.eval()


class _Positions(nn.Module):
    """:meth:`SetPerception.positions` as a module's forward (what :func:`fit_set` trains)."""

    def __init__(self, net: SetPerception):
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net.positions(x)


def perception_loss(out: torch.Tensor, goal: torch.Tensor, obstacles, mask) -> torch.Tensor:
    """The module docstring's ``L`` for ``out`` (N, 1 + K, 3) (:meth:`SetPerception.positions`)."""
    return set_loss(out[:, 1:], obstacles, mask) + (out[:, 0] - goal).square().sum(-1).mean()


def fit_perception(
    data: dict,
    *,
    slots: int,
    epochs: int,
    seed: int = 0,
    batch_size: int = 128,
    lr: float = 1e-3,
    progress: bool = True,
    init_trunk: dict | None = None,
) -> tuple[SetPerception, dict]:
    """(the network fitted on 80% of the scenes of ``data`` (a collection's columns), metrics on
    the other 20%: ``{"goal_rms_cm", "by_count": {n: {miss_rms_cm, miss_p90_cm, phantom_rms_cm,
    images}}, "train_images", "held_images"}``). ``init_trunk``: a beta-VAE encoder's state dict
    to start the conv stack from (then fine-tuned with the head); None: fresh weights."""
    from rmpl.perception.readout import held_out_scenes
    from rmpl.vision.train_vae import scene_ids
    from rmpl.vision.vae import to_float_image

    mask = data["obstacle_mask"].bool()
    keep = mask.any(1)
    pixels, mask = data["pixels"][keep], mask[keep]
    obstacles = data["obstacles_pos"][keep].float()
    goal = data["goal_pos"][keep].float()
    held = held_out_scenes(scene_ids(goal))
    if int((~held).sum()) == 0 or int(held.sum()) == 0:
        raise ValueError(f"{len(goal)} images are too few to hold out scenes")
    train = ~held
    ob_mean, ob_std = obstacles[train][mask[train]].mean(0), obstacles[train][mask[train]].std(0)
    g_mean, g_std = goal[train].mean(0), goal[train].std(0)
    mean = torch.cat([g_mean[None], ob_mean.expand(slots, 3)])
    std = torch.cat([g_std[None], ob_std.expand(slots, 3)]).clamp_min(1e-3)
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        net = SetPerception(pixels.shape[-2], slots, mean, std)
    if init_trunk is not None:
        net.trunk.load_state_dict(init_trunk)
    steps = max(1, epochs * int(train.sum()) // batch_size)
    out = fit_set(
        _Positions(net), lambda b: to_float_image(pixels[b]), obstacles, mask, train,
        steps, batch_size, lr=lr, seed=seed, desc="set perception",
        loss_fn=lambda o, b: perception_loss(o, goal[b], obstacles[b], mask[b]),
        progress=progress,
    )  # fmt: skip
    net.eval()
    miss, phantom = set_errors(out[:, 1:], obstacles, mask)
    per = summarise(miss, phantom, mask, held)
    goal_rms = float((out[held, 0] - goal[held]).square().sum(-1).mean().sqrt())
    metrics = {
        "goal_rms_cm": 100 * goal_rms,
        "by_count": {
            str(c): dict(zip(("miss_rms_cm", "miss_p90_cm", "phantom_rms_cm", "images"), v))
            for c, v in per.items()
        },
        "train_images": int(train.sum()),
        "held_images": int(held.sum()),
    }
    return net, metrics


def perception_settings(
    task, *, slots: int, scenes: int, epochs: int, seed: int, init: str | None = None
) -> dict:
    """What the cache key hashes: everything that changes the images or the fit. ``init``: the
    VAE whose encoder starts the conv stack (its directory name), or None for fresh weights (the
    key is then what it was before the option existed)."""
    from rmpl.env.scene import Arena

    st = {
        "format": FORMAT,
        "image_size": task.image_size,
        "camera": {
            "pos": list(Arena.FRONT_CAM_POS),
            "target": list(Arena.FRONT_CAM_TARGET),
            "fovy": Arena.FRONT_CAM_FOVY,
        },  # fmt: skip
        "obstacle_shapes": sorted(set(task.obstacle_shapes)),
        "shadows": bool(task.shadows),
        "counts": list(range(1, slots + 1)),
        "scenes": int(scenes),
        "seed": int(seed),
        "slots": int(slots),
        "epochs": int(epochs),
    }
    if init is not None:
        st["init"] = str(init)
    return st


def weights_digest(state: dict) -> str:
    """A short SHA-256 of a state dict (names, dtypes, shapes and values, in sorted order): what
    tells two VAE encoders apart when their directory names are the same."""
    import hashlib

    h = hashlib.sha256()
    for k in sorted(state):
        t = state[k].detach().cpu().contiguous()
        h.update(f"{k}:{t.dtype}:{tuple(t.shape)};".encode())
        h.update(t.numpy().tobytes() if t.dtype != torch.bfloat16 else t.float().numpy().tobytes())
    return h.hexdigest()[:16]


def _cached_init_digest(path: Path) -> str | None:
    """The encoder digest saved inside a cached ``model.pt`` (with its weights, in one atomic
    write), or None."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)["metrics"].get("init_digest")
    except Exception:  # noqa: BLE001 -- unreadable: fitted again, as for a missing digest
        return None


def resolve_set_perception(
    task,
    *,
    rmp: dict,
    slots: int,
    scenes: int,
    epochs: int,
    seed: int = 1,
    root: Path = ROOT,
    progress: bool = True,
    init_vae: tuple[str, dict] | None = None,
) -> tuple[SetPerception, Path]:
    """The cached perception for ``task``'s images (its render settings and obstacle shapes) with
    ``slots`` slots, collected on ``scenes`` scenes of 1..``slots`` obstacles (one start image
    each) and fitted for ``epochs`` epochs; collected and fitted first when missing (minutes:
    progress bars on stderr). ``init_vae``: (the VAE's name, its encoder's state dict) to start
    the conv stack from; the collection is shared with the fresh fit. Returns (the network, its
    directory). With ``init_vae`` the encoder's :func:`weights_digest` is stored beside the fit;
    a cached fit whose digest differs (the VAE was pretrained again under the same name) is
    fitted again, with a line on stderr."""
    import fcntl

    from rmpl.vision.cache import _key
    from rmpl.vision.collect import collect_brownian
    from rmpl.vision.dataset import collection_time, record_collection_time

    if scenes < 10 or epochs < 1 or slots < 1:
        raise ValueError(f"set perception: scenes={scenes} (>= 10), epochs={epochs}, slots={slots}")
    init = None if init_vae is None else init_vae[0]
    st = perception_settings(task, slots=slots, scenes=scenes, epochs=epochs, seed=seed, init=init)
    out = root / f"set_cnn_{task.image_size}px_{_key(st)}"
    data_st = {k: v for k, v in st.items() if k not in ("epochs", "init")}
    data_dir = root / f"data_{task.image_size}px_{_key(data_st)}"
    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".lock", "w") as lock:  # one process fits it; the others wait and load it
        fcntl.flock(lock, fcntl.LOCK_EX)
        digest = None if init_vae is None else weights_digest(init_vae[1])
        if (out / "model.pt").exists():
            cached = None if digest is None else _cached_init_digest(out / "model.pt")
            if digest is None or cached == digest:
                return SetPerception.load(out / "model.pt"), out
            print(f"[rmpl] {out} was fitted from other weights of {init} (digest {cached}, now "
                  f"{digest}): fitting it again", file=sys.stderr)  # fmt: skip
        data_file = data_dir / "collection.pt"
        t0 = time.time()  # the pretraining's wall-clock, in metrics.json (the results' compute)
        reused = data_file.exists()
        if reused:
            data = torch.load(data_file, weights_only=True)
        else:
            print(f"[rmpl] collecting {scenes} scenes for the set perception into {data_dir}",
                  file=sys.stderr)  # fmt: skip
            t = replace(task, pixels=True)
            td = collect_brownian(t, rmp=rmp, size=scenes, episode_length=1, seed=seed,
                                  counts=st["counts"], progress=progress)  # fmt: skip
            data = {k: td[k] for k in ("pixels", "goal_pos", "obstacles_pos", "obstacle_mask")}
            data_dir.mkdir(parents=True, exist_ok=True)
            torch.save(data, data_dir / "collection.tmp")
            os.replace(data_dir / "collection.tmp", data_file)
            record_collection_time(data_file, time.time() - t0)
        t_collect = collection_time(data_file)  # also when another fit collected it
        t1 = time.time()
        net, metrics = fit_perception(data, slots=slots, epochs=epochs, seed=seed,
                                      progress=progress,
                                      init_trunk=None if init_vae is None else init_vae[1])  # fmt: skip
        metrics = {"settings": st, "collection": str(data_dir), **metrics,
                   "collect_s": t_collect, "collect_reused": reused,
                   "train_s": time.time() - t1}  # fmt: skip
        if digest is not None:
            metrics["init_digest"] = digest
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
        net.save(out / "model.pt", metrics)
        return net, out


def format_metrics(metrics: dict) -> str:
    """The held-out set errors as a small table (cm)."""
    lines = [f"held-out scenes ({metrics['held_images']} images; fitted on "
             f"{metrics['train_images']}): goal rms {metrics['goal_rms_cm']:.1f} cm",
             f"{'obstacles':>9} {'miss rms':>9} {'miss p90':>9} {'phantom rms':>12}"]  # fmt: skip
    for c, v in metrics["by_count"].items():
        lines.append(f"{c:>9} {v['miss_rms_cm']:>9.1f} {v['miss_p90_cm']:>9.1f} "
                     f"{v['phantom_rms_cm']:>12.1f}")  # fmt: skip
    return "\n".join(lines)


def perception_for_run(task, rmp: dict, slots: int, cnn, progress=True, vae=None, vae_path=None):
    """:func:`resolve_set_perception` for a training run's task (its images and obstacle shapes:
    for C, the seen shapes only) and ``cnn`` (:class:`rmpl.settings.CnnSettings`); with
    ``cnn.init=vae`` the conv stack starts from the run's VAE encoder (``vae``, a
    :class:`rmpl.vision.vae.BetaVAE`, loaded from ``vae_path``)."""
    init_vae = None
    if cnn.init == "vae":
        if vae is None or vae_path is None:
            raise UsageError("obs.deploy.cnn.init=vae needs a run with a VAE (rmpl.eval run=DIR)")
        init_vae = (Path(vae_path).parent.name, vae.encoder.state_dict())
    return resolve_set_perception(task, rmp=rmp, slots=slots, scenes=cnn.scenes, epochs=cnn.epochs,
                                  seed=cnn.seed, progress=progress, init_vae=init_vae)  # fmt: skip
