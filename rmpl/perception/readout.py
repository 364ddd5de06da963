"""Positions read off the latent: a linear readout of the goal and the obstacles from z.

Not in the paper (its actor reads z alone). The readout is a ridge regression (the probe's,
:func:`rmpl.vision.probe.ridge_fit`) from the frozen encoder's latent mean to the positions
the pretraining collection recorded, fitted once per VAE and obstacle count and then frozen::

    goal_hat        = W_g^T [z, 1]                              (3)
    obstacles_hat_s = W_s^T [z, 1]     for slot s < n          (3 n)

``W_g`` is fitted on every image of the collection, ``W_s`` on the images that hold exactly
the training task's obstacle counts and have slot ``s`` filled (the slot means the same there as
in training). With ``padding`` (``ordered`` or ``repeat``; ``obs.deploy.source=padded``) every slot is
instead fitted on every image with 1 to n obstacles, an empty slot's label being a copy of a
present obstacle (:func:`padded_labels`), so that on fewer obstacles than slots the readout aims
its spare slots at obstacles that are there rather than at the positions a 3-obstacle scene would
have (phantom slots)::

    obstacles_hat_s = W_s^T [z, 1] ~ p_src(s)     src: rmpl.perception.slots.ordered_sources or padding_sources

The privileged labels enter pretraining only, as for the position head (``vision.label_weight``);
at run time the readout sees nothing but z. Because it is linear in z, it adds no information:
it hands the actor the positions in the form the state policy uses, together with the offsets
from the end effector ``goal_hat - x`` and ``obstacles_hat_s - x`` (:class:`LatentReadoutTransform`),
which were worth 12 points of success to the state policy.

Held-out quality: the fit is scored first on held-out scenes (an 80/20 split by scene, the
rms error per output in metres, ``metrics``), then refitted on all images.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from rmpl.errors import UsageError
from rmpl.perception.slots import ordered_sources, padding_sources
from rmpl.vision.probe import ridge_fit, ridge_predict

FORMAT = "rmpl-latent-readout"
PADDINGS = ("ordered", "repeat")  # labels of empty slots in a padded fit (padded_labels)


@dataclass
class LatentReadout:
    """``w_goal`` (d+1, 3), ``w_obstacles`` (n, d+1, 3): the ridge weights, intercept last."""

    w_goal: torch.Tensor
    w_obstacles: torch.Tensor
    metrics: dict

    @property
    def num_slots(self) -> int:
        return int(self.w_obstacles.shape[0])

    @property
    def latent_dim(self) -> int:
        return int(self.w_goal.shape[0]) - 1

    def __call__(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """z (..., d) -> (goal_hat (..., 3), obstacles_hat (..., 3 n)), in z's dtype."""
        wg, wo = self.w_goal.to(z), self.w_obstacles.to(z)
        goal = z @ wg[:-1] + wg[-1]
        obst = torch.einsum("...d,sdk->...sk", z, wo[:, :-1]) + wo[:, -1]
        return goal, obst.flatten(-2)

    def save(self, path: Path) -> None:
        tmp = path.with_name(path.name + ".tmp")
        torch.save({"format": FORMAT, "w_goal": self.w_goal, "w_obstacles": self.w_obstacles,
                    "metrics": self.metrics}, tmp)  # fmt: skip
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> LatentReadout:
        """Raises ValueError (one line) when ``path`` is missing, unreadable or not a readout."""
        try:
            p = torch.load(path, map_location="cpu", weights_only=True)
        except (OSError, RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile) as e:
            raise ValueError(
                f"latent readout {path} cannot be read ({type(e).__name__}: {e})"
            ) from None
        if not isinstance(p, dict) or p.get("format") != FORMAT:
            raise ValueError(f"{path} is not a latent readout")
        return cls(p["w_goal"].double(), p["w_obstacles"].double(), dict(p["metrics"]))

    def float(self) -> LatentReadout:
        """The same readout with float32 weights (what the env's transform multiplies by)."""
        return LatentReadout(self.w_goal.float(), self.w_obstacles.float(), self.metrics)


def padded_labels(obstacles: torch.Tensor, mask: torch.Tensor, how: str) -> torch.Tensor:
    """(N, M, 3) positions with ``mask`` (N, M), present slots first -> (N, M, 3) with every
    empty slot a copy of a present obstacle: ``ordered`` (:func:`rmpl.perception.slots.ordered_sources`, the
    slots keep their order along the segment) or ``repeat`` (:func:`rmpl.perception.slots.padding_sources`,
    cycling); rows without any obstacle are returned as they are."""
    if how not in PADDINGS:
        raise ValueError(f"readout padding {how!r}: one of {', '.join(PADDINGS)}")
    src = (padding_sources if how == "repeat" else ordered_sources)(mask)
    return torch.gather(obstacles, 1, src[..., None].expand_as(obstacles))


def _rms(y: torch.Tensor, yhat: torch.Tensor) -> float:
    """3-D rms error (m) of (N, 3) predictions."""
    return float((y - yhat).square().sum(1).mean().sqrt())


def held_out_scenes(groups: torch.Tensor, holdout: float = 0.2) -> torch.Tensor:
    """(N,) bool: the images of a ``holdout`` share of the scenes (``groups``: scene ids), drawn
    with seed 0 -- the held-out split of :func:`fit_readout` and of the set CNN."""
    scenes = torch.unique(groups)
    perm = scenes[torch.randperm(len(scenes), generator=torch.Generator().manual_seed(0))]
    return torch.isin(groups, perm[: int(len(perm) * holdout)])


def fit_readout(
    z: torch.Tensor,
    goal: torch.Tensor,
    obstacles: torch.Tensor,
    mask: torch.Tensor,
    counts: tuple[int, ...],
    num_slots: int,
    groups: torch.Tensor,
    lam: float = 1e-3,
    holdout: float = 0.2,
    padding: str | None = None,
) -> LatentReadout:
    """The readout of the module docstring from latents ``z`` (N, d), labels ``goal`` (N, 3),
    ``obstacles`` (N, M, 3) with ``mask`` (N, M), present slots first; ``counts``: the obstacle
    counts whose images fit the obstacle slots; ``groups`` (N,): scene ids for the held-out split;
    ``padding``: None (slot s on the images with it filled) or how :func:`padded_labels` fills
    the empty slots of images with fewer obstacles (then every slot fits on every such image)."""
    z, goal, obstacles = z.double(), goal.double(), obstacles.double()
    n_ob = mask.sum(1)
    in_counts = torch.isin(n_ob, torch.as_tensor(counts, dtype=n_ob.dtype))
    if padding is not None:
        obstacles = padded_labels(obstacles, mask, padding)
        mask = (n_ob > 0)[:, None].expand_as(mask)
    held = held_out_scenes(groups, holdout)
    metrics: dict = {"counts": list(counts), "n_images": len(z), "padding": padding}

    def fit(rows: torch.Tensor, y: torch.Tensor, name: str) -> torch.Tensor:
        tr, va = rows & ~held, rows & held
        if int(tr.sum()) <= z.shape[1] + 1 or int(va.sum()) == 0:
            raise ValueError(
                f"readout {name}: {int(tr.sum())} training / {int(va.sum())} held-out images "
                f"with obstacle counts {list(counts)} is too few"
            )
        w = ridge_fit(z[tr], y[tr], lam)
        metrics[f"rms_m/{name}"] = _rms(y[va], ridge_predict(w, z[va]))
        metrics[f"n_fit/{name}"] = int(rows.sum())
        return ridge_fit(z[rows], y[rows], lam)

    w_goal = fit(torch.ones(len(z), dtype=torch.bool), goal, "goal")
    w_ob = [fit(in_counts & mask[:, s], obstacles[:, s], f"obstacle{s}") for s in range(num_slots)]
    return LatentReadout(w_goal, torch.stack(w_ob), metrics)


def readout_counts(num_obstacles: int, min_obstacles: int | None) -> tuple[int, ...]:
    """The obstacle counts a task trains on."""
    lo = num_obstacles if min_obstacles is None else int(min_obstacles)
    return tuple(range(lo, int(num_obstacles) + 1))


def resolve_readout(
    vae_path: str,
    vae,
    counts: tuple[int, ...],
    num_slots: int,
    padding: str | None = None,
    setting: str = "obs.readout=true",
) -> tuple:
    """(readout, info) for the VAE at ``vae_path``: ``readout_n{counts}_s{slots}[_{padding}].pt``
    beside it, fitted from the VAE's own collection (its folder's ``dataset/``, else
    ``outputs/vae/data_*`` from the VAE's recorded settings) the first time it is asked for.
    ``setting`` names what asked for it in a usage error."""
    from rmpl.vision.cache import global_rng_kept

    vdir = Path(vae_path).parent
    tail = f"_{padding}" if padding else ""
    path = vdir / f"readout_n{''.join(map(str, counts))}_s{num_slots}{tail}.pt"
    with (vdir / ".readout.lock").open("w") as lock:  # parallel jobs: one fits, the others wait
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.exists():
            with global_rng_kept():  # a first fit must not change the run that asked for it
                _fit_and_save(vae_path, vae, counts, num_slots, path, padding, setting)
    try:
        ro = LatentReadout.load(path)
    except ValueError as e:
        raise UsageError(f"{setting}: {e}; delete it to fit it again") from None
    print(f"[rmpl] latent readout {path}: held-out rms " + ", ".join(
        f"{k.split('/')[1]} {v * 100:.1f} cm" for k, v in ro.metrics.items() if k.startswith("rms_m/")
    ))  # fmt: skip
    return ro, {"path": str(path), "metrics": json.loads(json.dumps(ro.metrics))}


def _fit_and_save(
    vae_path: str,
    vae,
    counts: tuple[int, ...],
    num_slots: int,
    path: Path,
    padding: str | None,
    setting: str,
) -> None:
    """Fit the readout of :func:`resolve_readout` on the VAE's collection and save it to ``path``."""
    from rmpl.vision.cache import dataset_dir
    from rmpl.vision.dataset import load_dataset
    from rmpl.vision.probe import encode_dataset
    from rmpl.vision.train_vae import scene_ids
    from rmpl.vision.vae import load_vae

    vdir = Path(vae_path).parent
    _, meta = load_vae(vae_path)
    settings = meta.get("settings")
    data_dir = dataset_dir(settings) if settings else None
    if (vdir / "dataset").exists():  # the layout of rmpl.pretrain without a shared cache
        data_dir = vdir / "dataset"
    if data_dir is None or not data_dir.exists():
        raise UsageError(
            f"{setting} fits its readout on the VAE's collection, which is not "
            f"here ({data_dir}); run python -m rmpl.pretrain with the run's env and "
            "vision settings"
        )
    data = load_dataset(data_dir)
    print(f"[rmpl] fitting the latent readout of {vae_path} on {data_dir}", flush=True)
    z, _ = encode_dataset(vae, data["pixels"])
    try:
        ro = fit_readout(
            z, data["goal_pos"], data["obstacles_pos"], data["obstacle_mask"].bool(),
            counts, num_slots, scene_ids(data["goal_pos"]), padding=padding,
        )  # fmt: skip
    except ValueError as e:  # too few images for a slot: a collection too small
        raise UsageError(f"{setting}: {data_dir}: {e}") from None
    ro.save(path)


class LatentReadoutTransform(Transform):
    """``z``, ``ee_pos`` -> ``goal_hat`` (3), ``obstacles_hat`` (3 n), ``goal_hat_rel`` =
    goal_hat - x (3), ``obstacles_hat_rel`` = obstacles_hat_s - x (3 n).

    ``truth=True`` (the diagnostic ``eval.privileged=positions``): the same keys from the simulator's
    ``goal_pos`` and obstacle slots instead of the readout (empty slots read 0), so that a
    policy trained on the readout can be evaluated with perfect perception of the positions
    (z itself still comes from the image). With ``truth`` the actor can also *train* on the
    simulator's positions and be deployed on the readout's (``obs.readout_train=truth``).

    ``noise`` (m, truth only): each position (the goal and every present obstacle) is moved by
    an offset drawn once per episode, ``e ~ N(0, noise^2 I_3)`` -- the readout's error is
    mostly such a per-scene bias (the same scene reads the same), so a policy trained on truth
    plus this offset has seen errors of the size it meets when deployed on the readout.

    ``hold`` (readout only; ``obs.deploy.hold``, for static scenes): the positions are read
    once, from z at the episode's first observation (the arm in its start pose), and held for
    the episode; the offsets from the hand still follow x. The readout's error grows once the
    arm moves; a static obstacle does not.

    ``readout`` may instead be a :class:`rmpl.perception.set_cnn.SetPerception`, which reads
    the image (its ``in_key``, ``"pixels"``) rather than z (``obs.deploy.source=set_cnn``)."""

    OUT = ("goal_hat", "obstacles_hat", "goal_hat_rel", "obstacles_hat_rel")

    def __init__(
        self,
        readout: LatentReadout,
        truth: bool = False,
        noise: float = 0.0,
        seed: int = 0,
        hold: bool = False,
    ):
        if noise < 0 or (noise > 0 and not truth):
            raise ValueError(f"readout noise {noise} needs truth=True and must be >= 0")
        if hold and truth:
            raise ValueError("readout hold reads z once per episode; truth=True reads no z")
        self.hold, self.held = bool(hold), None
        # what the readout reads: z, or the image for rmpl.perception.set_cnn.SetPerception
        self.source = getattr(readout, "in_key", "z")
        ins = [self.source, "ee_pos"] + (["goal_pos", "obstacles"] if truth else [])
        super().__init__(in_keys=ins, out_keys=list(self.OUT))
        self.readout = readout.float()  # cast once, not at every step
        self.truth = bool(truth)
        self.noise = float(noise)
        self.gen = torch.Generator().manual_seed(int(seed))
        self.offset = torch.zeros(1 + readout.num_slots, 3)  # goal, then the obstacle slots

    def _call(self, td: TensorDictBase) -> TensorDictBase:
        from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES

        x = td.get("ee_pos")
        n = self.readout.num_slots
        if self.truth:
            goal = td.get("goal_pos")
            ob = td.get("obstacles").unflatten(-1, (MAX_OBSTACLES, OBSTACLE_FEATURES))
            present = ob[..., :n, :1]
            goal = goal + self.offset[0].to(goal)
            obst = ((ob[..., :n, 1:4] + self.offset[1:].to(goal)) * present).flatten(-2)
        elif self.held is not None:
            goal, obst = self.held
        else:
            goal, obst = self.readout(td.get(self.source))
        td.set("goal_hat", goal)
        td.set("obstacles_hat", obst)
        td.set("goal_hat_rel", goal - x)
        rel = obst.unflatten(-1, (n, 3)) - x.unsqueeze(-2)
        td.set("obstacles_hat_rel", rel.flatten(-2))
        return td

    def _reset(self, td, td_reset):
        if self.noise:
            self.offset = torch.randn(self.offset.shape, generator=self.gen) * self.noise
        if self.hold:
            self.held = None
            td_reset = self._call(td_reset)
            self.held = (td_reset["goal_hat"].clone(), td_reset["obstacles_hat"].clone())
            return td_reset
        return self._call(td_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        n = self.readout.num_slots
        for key, size in zip(self.OUT, (3, 3 * n, 3, 3 * n)):
            spec[key] = Unbounded((size,), dtype=torch.float32, device=spec.device)
        return spec


class PerceivedObstacles(Transform):
    """``obstacles_hat`` (3 n) -> ``obstacles_perceived`` (the env's obstacle-state layout,
    rows of ``[active, position, half extents, one-hot shape]``): each readout slot as a sphere
    of a fixed ``radius`` at the position read off z, for the analytic collision leaf
    (:mod:`rmpl.rmp.collision`) to avoid what the camera saw (``eval.collision_leaf=perceived``;
    not the paper's), or for the clearance features (:class:`rmpl.obs.ClearanceFeatures`). The
    readout gives no size or shape, so every slot is the same sphere::

        obstacles_perceived_s = [1, obstacles_hat_s, radius (3), one-hot(sphere)]   s < n
        obstacles_perceived_s = 0                                                    s >= n

    ``depth_margin`` ``L`` (m; ``obs.deploy.depth_margin``, a deployment margin): a single camera
    places an object worst along its own ray, so each
    slot instead becomes a row of ``m`` spheres along the ray from the camera ``c`` through
    ``p_hat``, out to ``L`` on either side::

        u   = (p_hat - c) / |p_hat - c|
        p_j = p_hat + t_j u,    t_j = -L + 2 L j / (m - 1),   j = 0 .. m - 1
        m   = 2 ceil(2 L / radius) + 1      (spacing s = 2 L / (m - 1) <= radius / 2)

    The union of the spheres lies inside the capsule of the same radius around the segment
    ``[p_hat - L u, p_hat + L u]`` and contains every point of it deeper than
    ``radius - sqrt(radius^2 - s^2 / 4) <= 0.032 radius``, so a distance to the row is the
    capsule's distance to within that (tests/test_readout.py). ``L = 0`` is the single sphere.
    The rows are the slots' ``m`` spheres in slot order, zero-padded to at least
    ``MAX_OBSTACLES`` rows (consumers read ``(-1, OBSTACLE_FEATURES)``).
    """

    def __init__(
        self,
        num_slots: int,
        radius: float,
        out_key: str = "obstacles_perceived",
        depth_margin: float = 0.0,
        camera_pos=None,
    ):
        from rmpl.env.scene import Arena
        from rmpl.env.task import MAX_OBSTACLES

        if not 0 < num_slots <= MAX_OBSTACLES or not radius > 0 or not depth_margin >= 0:
            raise ValueError(
                f"perceived obstacles: {num_slots} slots of radius {radius} m, depth margin "
                f"{depth_margin} m"
            )
        super().__init__(in_keys=["obstacles_hat"], out_keys=[out_key])
        self.num_slots, self.radius = int(num_slots), float(radius)
        self.depth_margin = float(depth_margin)
        half = math.ceil(2 * self.depth_margin / self.radius)
        self.per_slot = 2 * half + 1
        self.rows = max(MAX_OBSTACLES, self.num_slots * self.per_slot)
        cam = Arena.FRONT_CAM_POS if camera_pos is None else camera_pos
        self.register_buffer("camera_pos", torch.as_tensor(cam, dtype=torch.float32))
        t = torch.linspace(-self.depth_margin, self.depth_margin, self.per_slot)
        self.register_buffer("ray_steps", t if self.per_slot > 1 else torch.zeros(1))

    def centres(self, pos: torch.Tensor) -> torch.Tensor:
        """(..., n, 3) slot positions -> (..., n * m, 3) sphere centres (class docstring)."""
        if self.per_slot == 1:
            return pos
        ray = pos - self.camera_pos.to(pos)
        u = ray / ray.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        c = pos[..., None, :] + self.ray_steps.to(pos)[:, None] * u[..., None, :]
        return c.flatten(-3, -2)

    def _call(self, td: TensorDictBase) -> TensorDictBase:
        from rmpl.env.task import OBSTACLE_FEATURES, SHAPES

        centres = self.centres(td.get("obstacles_hat").unflatten(-1, (self.num_slots, 3)))
        k = centres.shape[-2]
        out = centres.new_zeros(*centres.shape[:-2], self.rows, OBSTACLE_FEATURES)
        out[..., :k, 0] = 1.0
        out[..., :k, 1:4] = centres
        out[..., :k, 4:7] = self.radius
        out[..., :k, 7 + SHAPES.index("sphere")] = 1.0
        td.set(self.out_keys[0], out.flatten(-2))
        return td

    def _reset(self, td, td_reset):
        return self._call(td_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        from rmpl.env.task import OBSTACLE_FEATURES

        size = self.rows * OBSTACLE_FEATURES
        spec[self.out_keys[0]] = Unbounded((size,), dtype=torch.float32, device=spec.device)
        return spec


__all__ = [
    "LatentReadout", "LatentReadoutTransform", "PerceivedObstacles", "fit_readout", "held_out_scenes",
    "resolve_readout",
]  # fmt: skip
