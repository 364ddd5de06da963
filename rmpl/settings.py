"""Typed settings, decoded once from the Hydra config by the entry points (train, eval, pretrain).

Every builder below the entry points takes these objects (or plain arguments), never ``cfg``::

    RunSettings          seed, device, threads                      (top level)
    task_config(env)     rmpl.env.TaskConfig                        (env.*)
    ObsSettings          what the actor and critic read             (obs.*, set by obs= and perception=)
      DeploySettings     where the deployed positions come from     (obs.deploy.*)
        CnnSettings      the obstacle-set CNN                       (obs.deploy.cnn.*)
    Reading              how one env reads the positions (training, periodic evaluation, deployed)
    RmpSettings          the RMP tree                               (rmp.*)
    VisionSettings       the beta-VAE and its collection            (vision.*)
    EvalSettings         an evaluation                              (eval.*, policy, record)
    CollectorSettings    envs per run                               (collector.*)
    AlgoSettings         TD3 + PER (rmpl.train_settings)            (algo.*)
    TrainerSettings      the training run (rmpl.train_settings)     (trainer.*)

Each ``from_cfg(cfg)`` (or ``from_dict(d)``, for a run's stored config) checks its values; a bad
one raises :class:`rmpl.errors.UsageError` with one line naming the setting (the entry points
print it as ``error: ...`` and exit with code 2). The dataclass defaults are what a config
without the key means (a run stored before the key existed).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

from omegaconf import OmegaConf

from rmpl.env.task import TaskConfig, validate
from rmpl.errors import UsageError


def _container(node) -> dict:
    """A config node (or a plain dict) as a plain dict, interpolations resolved."""
    if isinstance(node, dict):
        return node
    return OmegaConf.to_container(node, resolve=True)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _check_keys(cls, d: dict, where: str, *, ignore: tuple[str, ...] = ()) -> None:
    """Unknown keys of the ``where`` group are an error (one line, the known keys listed)."""
    names = {f.name for f in fields(cls)} | set(ignore)
    unknown = sorted(set(d) - names)
    if unknown:
        known = ", ".join(sorted(names - set(ignore)))
        raise UsageError(f"{where}.{unknown[0]} is not a setting; known: {known}")


def _checked(cls, d, where: str):
    """``cls(**d)`` for a flat settings group ``d`` (a config node or a dict), its keys checked."""
    d = _container(d or {})
    _check_keys(cls, d, where)
    return cls(**d)


def _choice(where: str, value, allowed: tuple) -> None:
    if value not in allowed:
        raise UsageError(f"{where}={value!r}; allowed: {', '.join(map(str, allowed))}")


def _flag(where: str, value) -> None:
    if not isinstance(value, bool):
        raise UsageError(f"{where}={value!r} must be true or false")


def _metres(where: str, value, *, positive: bool = False) -> None:
    ok = _is_number(value) and (value > 0 if positive else value >= 0)
    if not ok:
        raise UsageError(
            f"{where}={value!r} must be a number {'> 0' if positive else '>= 0'} (metres)"
        )


# --------------------------------------------------------------------------- the run
@dataclass(frozen=True)
class RunSettings:
    """``seed`` (a non-negative integer: the run's RNG streams and its training scenes),
    ``device`` (cpu, cuda, cuda:N) and ``threads`` (torch threads of the job, >= 1; how fast,
    not what, it computes)."""

    seed: int = 0
    device: str = "cpu"
    threads: int = 1

    def __post_init__(self):
        if not _is_int(self.seed) or self.seed < 0:
            raise UsageError(f"seed={self.seed!r} must be a non-negative integer")
        if not _is_int(self.threads) or self.threads < 1:
            raise UsageError(f"threads={self.threads!r} must be a positive integer")
        dev = str(self.device)
        if not (dev == "cpu" or dev == "cuda" or (dev.startswith("cuda:") and dev[5:].isdigit())):
            raise UsageError(f"device={self.device!r}; allowed: cpu, cuda, cuda:N")

    @classmethod
    def from_cfg(cls, cfg) -> RunSettings:
        return cls(seed=cfg.get("seed", 0), device=cfg.get("device", "cpu"),
                   threads=cfg.get("threads", 1))  # fmt: skip


# --------------------------------------------------------------------------- env
def task_config(env_cfg, *, pixels: bool) -> TaskConfig:
    """``TaskConfig`` from the ``env`` config group (unknown keys are an error)."""
    env_cfg = _container(env_cfg)
    names = {f.name for f in fields(TaskConfig)}
    unknown = sorted(set(env_cfg) - names)
    if unknown:
        raise UsageError(
            f"env.{unknown[0]} is not a setting of the env; known: {', '.join(sorted(names))}"
        )
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in env_cfg.items()}
    cfg = TaskConfig(**kw, pixels=pixels)
    validate(cfg)
    return cfg


# --------------------------------------------------------------------------- collector
BACKENDS = ("parallel", "serial")
MAX_ENVS = 1000  # env seeds 1000 * (seed + 1) + i stay distinct across seeds (rmpl.parallel)


@dataclass(frozen=True)
class CollectorSettings:
    """``collector.num_envs`` (a positive integer, at most :data:`MAX_ENVS`) and
    ``collector.backend`` (:data:`BACKENDS`)."""

    num_envs: int = 1
    backend: str = "parallel"

    def __post_init__(self):
        n = self.num_envs
        if not _is_int(n) or not 0 < n <= MAX_ENVS:
            raise UsageError(
                f"collector.num_envs={n!r} must be a positive integer (at most {MAX_ENVS})"
            )
        if self.backend not in BACKENDS:
            raise UsageError(f"collector.backend={self.backend!r}; allowed: {', '.join(BACKENDS)}")

    @classmethod
    def from_cfg(cls, cfg) -> CollectorSettings:
        c = _container(cfg.get("collector") or {})
        return cls(num_envs=c.get("num_envs", 1), backend=c.get("backend", "parallel"))


def check_collector_config(cfg) -> int:
    """``collector.num_envs``, checked (:class:`CollectorSettings`)."""
    return CollectorSettings.from_cfg(cfg).num_envs


# --------------------------------------------------------------------------- perception
CNN_INITS = ("fresh", "vae")


@dataclass(frozen=True)
class CnnSettings:
    """``obs.deploy.cnn``: the obstacle-set CNN's collection and fit (:mod:`rmpl.perception.set_cnn`):
    ``scenes`` scenes of 1..n obstacles (one start image each), ``epochs``, the collection's
    ``seed``, and ``init`` (``vae``: the conv stack starts from the run's VAE encoder; ``fresh``)."""

    scenes: int = 40000
    epochs: int = 10
    seed: int = 1
    init: str = "vae"

    def __post_init__(self):
        for name, lo in (("scenes", 10), ("epochs", 1), ("seed", 0)):
            v = getattr(self, name)
            if not _is_int(v) or v < lo:
                raise UsageError(f"obs.deploy.cnn.{name}={v!r} must be an integer >= {lo}")
        if self.init not in CNN_INITS:
            raise UsageError(f"obs.deploy.cnn.init={self.init!r}; allowed: {', '.join(CNN_INITS)}")

    @classmethod
    def from_dict(cls, d, where: str = "obs.deploy.cnn") -> CnnSettings:
        return _checked(cls, d, where)


DEPLOY_SOURCES = ("readout", "padded", "set_cnn")


@dataclass(frozen=True)
class DeploySettings:
    """``obs.deploy``: what a run with a readout (``obs.readout=true``) reads when deployed
    (``rmpl.eval``, from the run's stored config; training reads ``obs.readout_train``):

    * ``source``: ``readout`` (the linear readout of z, :mod:`rmpl.perception.readout`),
      ``padded`` (that readout refitted on 1..n obstacles, each empty slot labelled by an ordered
      copy of a present one) or ``set_cnn`` (the obstacle-set CNN, :mod:`rmpl.perception.set_cnn`);
    * ``hold``: read the episode's first image and hold the positions (static obstacles only:
      with moving ones every image is read);
    * ``depth_margin`` (m): each sphere at a perceived position (the clearance features' and the
      perceived collision leaf's) becomes a row of spheres along the camera's ray, +- the margin;
    * ``cnn``: the set CNN's settings (:class:`CnnSettings`).

    A run stored without it (before the setting existed) is deployed as it was evaluated then:
    the readout of every image, no margin (the defaults)."""

    source: str = "readout"
    hold: bool = False
    depth_margin: float = 0.0
    cnn: CnnSettings = field(default_factory=CnnSettings)

    def __post_init__(self):
        _choice("obs.deploy.source", self.source, DEPLOY_SOURCES)
        _flag("obs.deploy.hold", self.hold)
        _metres("obs.deploy.depth_margin", self.depth_margin)

    @property
    def is_default(self) -> bool:
        return (self.source, self.hold, self.depth_margin) == ("readout", False, 0)

    @classmethod
    def from_dict(cls, d, where: str = "obs.deploy") -> DeploySettings:
        d = dict(_container(d or {}))
        _check_keys(cls, d, where)
        cnn = CnnSettings.from_dict(d.pop("cnn", None), f"{where}.cnn")
        return cls(**d, cnn=cnn)


@dataclass(frozen=True)
class Reading:
    """How one env reads the positions a readout actor sees (:func:`rmpl.obs.observation_transforms`):
    ``truth`` the simulator's positions instead of the readout's (training with
    ``obs.readout_train=truth``, or the ``eval.privileged=positions`` diagnostic), moved per
    episode by ``noise`` m per axis (truth only); ``hold`` the first reading of an episode held;
    ``depth_margin`` (m) the perceived spheres stretched along the camera's ray. The default is
    the readout of every image (the periodic evaluations of training)."""

    truth: bool = False
    noise: float = 0.0
    hold: bool = False
    depth_margin: float = 0.0

    def __post_init__(self):
        if self.noise < 0 or (self.noise > 0 and not self.truth):
            raise ValueError(f"readout noise {self.noise} needs truth=True and must be >= 0")
        if self.hold and self.truth:
            raise ValueError("a held reading reads the image once per episode; truth reads none")
        if self.depth_margin < 0:
            raise ValueError(f"depth margin {self.depth_margin} must be >= 0")


OBS_KINDS = ("state", "vision")
PADDINGS = ("zeros", "repeat")
CRITICS = ("same", "privileged")
FEATURES = ("full", "position", "clearance")
READOUT_TRAIN = ("latent", "truth")
# image-only settings: a state observation ignores them (conf/obs/state.yaml)
IMAGE_ONLY = ("readout", "readout_train", "readout_noise", "actor_latent", "deploy")
# keys of older runs' stored obs config that this version no longer has, with the value that
# meant "off" (a run trained with another value is refused with one line)
RETIRED_OBS = {"obstacle_noise": 0.0}


@dataclass(frozen=True)
class ObsSettings:
    """What the actor and the critic read (``obs.*``; :mod:`rmpl.obs` has the layouts).

    ``kind``: ``state`` (privileged) or ``vision`` (``[q, qd, x, xd, z]``); ``relative`` (state):
    the offsets from the hand; ``obstacle_padding``: empty obstacle slots of a state (``zeros``,
    ``repeat``); ``obstacle_velocity`` (state); ``critic``: ``same`` or ``privileged`` (an
    asymmetric critic on the state); ``obstacle_features``: ``full`` slots, ``position`` (state:
    no size or shape) or ``clearance`` (the arm's clearance per link group; with vision to spheres
    of ``clearance_radius`` m at the readout's positions); ``actor_latent`` (vision with a
    readout): z in the actor's input; ``readout`` (vision): the positions read off z join it,
    trained on ``readout_train`` (``latent``, or ``truth``: the simulator's positions moved by
    ``readout_noise`` m per episode) and deployed as ``deploy`` says; ``vae_checkpoint``: a VAE
    file instead of the cache. For ``kind=state`` the image-only settings (:data:`IMAGE_ONLY`)
    are ignored."""

    kind: str = "vision"
    relative: bool = False
    obstacle_padding: str = "zeros"
    obstacle_velocity: bool = False
    critic: str = "same"
    obstacle_features: str = "full"
    clearance_radius: float = 0.06
    actor_latent: bool = True
    readout: bool = False
    readout_train: str = "latent"
    readout_noise: float = 0.0
    vae_checkpoint: str | None = None
    deploy: DeploySettings = field(default_factory=DeploySettings)

    def __post_init__(self):
        _choice("obs.kind", self.kind, OBS_KINDS)
        for name in ("relative", "obstacle_velocity", "actor_latent", "readout"):
            _flag(f"obs.{name}", getattr(self, name))
        _choice("obs.obstacle_padding", self.obstacle_padding, PADDINGS)
        _choice("obs.critic", self.critic, CRITICS)
        _choice("obs.obstacle_features", self.obstacle_features, FEATURES)
        _choice("obs.readout_train", self.readout_train, READOUT_TRAIN)
        _metres("obs.readout_noise", self.readout_noise)
        vision = self.kind == "vision"
        if self.readout and not vision:
            raise UsageError("obs.readout=true needs obs.kind=vision (it reads the latent z)")
        if self.readout_train == "truth" and not self.readout:
            raise UsageError("obs.readout_train=truth needs obs.readout=true")
        if self.readout_noise and self.readout_train != "truth":
            raise UsageError(
                f"obs.readout_noise={self.readout_noise} needs obs.readout_train=truth"
            )
        if not self.actor_latent and not self.readout:
            raise UsageError("obs.actor_latent=false needs obs.kind=vision with obs.readout=true")
        if self.obstacle_features == "position" and vision:
            raise UsageError("obs.obstacle_features=position needs obs.kind=state")
        if self.obstacle_features == "clearance":
            if vision and not self.readout:
                raise UsageError(
                    "obs.obstacle_features=clearance with obs.kind=vision needs obs.readout=true "
                    "(the clearance is measured to the readout's positions)"
                )
            if self.obstacle_velocity:
                raise UsageError(
                    "obs.obstacle_features=clearance does not carry obs.obstacle_velocity"
                )
            if vision:
                _metres("obs.clearance_radius", self.clearance_radius, positive=True)
        if not self.readout and not self.deploy.is_default:
            raise UsageError(
                f"obs.deploy.source={self.deploy.source} (hold {self.deploy.hold}, depth margin "
                f"{self.deploy.depth_margin}) needs obs.readout=true: it deploys the positions "
                "a readout policy reads"
            )

    @classmethod
    def from_dict(cls, d, where: str = "obs") -> ObsSettings:
        """From an ``obs`` config (Hydra's, or a run's stored one). A run stored before
        ``obs.deploy`` existed gets the defaults (module docstring of :class:`DeploySettings`);
        a retired setting at a value other than "off" is refused (:data:`RETIRED_OBS`)."""
        d = dict(_container(d or {}))
        for key, off in RETIRED_OBS.items():
            if key in d and d.pop(key) not in (off, None):
                raise UsageError(
                    f"{where}: trained with obs.{key}, which this version no longer has; "
                    "evaluate it with the version that trained it"
                )
        _check_keys(cls, d, where)
        if d.get("kind", "vision") == "state":  # the image-only settings do not apply
            for key in IMAGE_ONLY:
                d.pop(key, None)
        deploy = DeploySettings.from_dict(d.pop("deploy", None), f"{where}.deploy")
        return cls(**d, deploy=deploy)

    @classmethod
    def from_cfg(cls, cfg) -> ObsSettings:
        return cls.from_dict(cfg.obs)

    def critic_state(self) -> ObsSettings:
        """The privileged state a ``critic=privileged`` critic reads: the relative state with
        this observation's padding and velocities (the relative features were the better state
        input, whatever ``relative`` says for the actor)."""
        return ObsSettings(
            kind="state",
            relative=True,
            obstacle_padding=self.obstacle_padding,
            obstacle_velocity=self.obstacle_velocity,
        )

    def training(self) -> Reading:
        """The reading the actor trains on (``obs.readout_train``, ``obs.readout_noise``)."""
        if self.readout and self.readout_train == "truth":
            return Reading(truth=True, noise=float(self.readout_noise))
        return Reading()

    def deployed(self, moving: bool = False) -> Reading:
        """The reading it is deployed on (``obs.deploy``); ``moving``: the scene's obstacles
        move, so a held first reading would go stale (then every image is read)."""
        if not self.readout:
            return Reading()
        d = self.deploy
        return Reading(hold=d.hold and not moving, depth_margin=float(d.depth_margin))


# --------------------------------------------------------------------------- the RMP tree
@dataclass(frozen=True)
class RmpSettings:
    """The RMP tree (``rmp.*``, conf/rmp/rpl.yaml; :func:`rmpl.stack.make_rmpflow` builds the
    leaves from it; these are the tree's only defaults) and the control cost ``ctrl_cost`` of the reward."""

    baseline: bool = True
    baseline_kind: str = "paper"
    baseline_gain: float | None = 4.0
    baseline_damping: float | None = 4.0
    baseline_metric: float = 1.0
    baseline_near_boost: float = 0.0
    baseline_near_length: float = 0.1
    action_scale: float = 3.0
    reactive_metric: float = 1.0
    reactive_damping: float = 0.5
    joint_limits: bool = True
    ctrl_cost: float = 0.05
    collision: bool = False
    collision_metric: float = 10.0
    collision_radius: float = 0.1
    collision_gain: float = 2.0
    collision_length: float = 0.02
    collision_damping: float = 4.0

    def __post_init__(self):
        for name in ("baseline", "joint_limits", "collision"):
            _flag(f"rmp.{name}", getattr(self, name))
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type.startswith("float") and not (v is None and "None" in f.type):
                if not _is_number(v):
                    raise UsageError(f"rmp.{f.name}={v!r} must be a number")
        if not self.action_scale > 0:
            raise UsageError(f"rmp.action_scale={self.action_scale} must be > 0")

    @classmethod
    def from_dict(cls, d, where: str = "rmp") -> RmpSettings:
        return _checked(cls, d, where)

    @classmethod
    def of(cls, rmp) -> RmpSettings:
        """``rmp`` as settings (a dict such as ``{"baseline": True}`` is checked)."""
        return rmp if isinstance(rmp, cls) else cls.from_dict(rmp)

    @classmethod
    def from_cfg(cls, cfg) -> RmpSettings:
        return cls.from_dict(cfg.rmp)

    def as_dict(self) -> dict:
        return asdict(self)

    def with_collision(self) -> RmpSettings:
        return replace(self, collision=True)


# --------------------------------------------------------------------------- the VAE
RECON_WEIGHTS = ("none", "saturation", "background", "saturation_shadow")


@dataclass(frozen=True)
class VisionSettings:
    """The beta-VAE, its training and its collection (``vision.*``, conf/vision/vae.yaml;
    :mod:`rmpl.pretrain`). ``num_threads`` is how fast it trains, not what: it is not in the
    cache key. The defaults of the reconstruction weighting are the plain loss (what a config
    from before those settings meant), not conf's."""

    latent_dim: int = 16
    beta_max: float = 1.0
    anneal_steps: int = 1000
    epochs: int = 10
    batch_size: int = 128
    lr: float = 1e-3
    recon_weight: str = "none"
    weight_scale: float = 0.0
    weight_threshold: float = 0.1
    free_bits: float = 0.0
    num_threads: int = 2
    dataset_size: int = 30000
    episode_length: int = 20
    ou_theta: float = 0.15
    ou_sigma: float = 0.6
    label_weight: float = 0.0

    def __post_init__(self):
        for name in ("latent_dim", "epochs", "batch_size", "num_threads", "dataset_size",
                     "episode_length"):  # fmt: skip
            v = getattr(self, name)
            if not _is_int(v) or v < 1:
                raise UsageError(f"vision.{name}={v!r} must be a positive integer")
        if not _is_int(self.anneal_steps) or self.anneal_steps < 0:
            raise UsageError(f"vision.anneal_steps={self.anneal_steps!r} must be an integer >= 0")
        for name in ("beta_max", "lr", "weight_scale", "weight_threshold", "free_bits",
                     "ou_theta", "ou_sigma", "label_weight"):  # fmt: skip
            v = getattr(self, name)
            if not _is_number(v) or v < 0:
                raise UsageError(f"vision.{name}={v!r} must be a number >= 0")
        if self.recon_weight is not None:
            _choice("vision.recon_weight", self.recon_weight, RECON_WEIGHTS)

    @classmethod
    def from_dict(cls, d, where: str = "vision") -> VisionSettings:
        return _checked(cls, d, where)

    @classmethod
    def from_cfg(cls, cfg) -> VisionSettings:
        return cls.from_dict(cfg.vision)


# --------------------------------------------------------------------------- an evaluation
POLICIES = ("learned", "zero", "random", "heuristic", "oracle")
SCENES = {"validation": 5_000_000, "test": 9_000_000}  # first scene seed (docs/protocol.md)
TEST_SCENES = 100  # the test range is 9e6 + i, i < 100
PRIVILEGED = ("none", "positions", "leaf")
COLLISION_LEAVES = ("none", "perceived")


@dataclass(frozen=True)
class EvalSettings:
    """An evaluation (``eval.*``, with the top-level ``policy`` and ``record``; :mod:`rmpl.eval`).

    ``trials`` per run (and per obstacle count of ``obstacle_counts``) on the scenes ``scenes``
    (``validation``: seeds 5e6 + i; ``test``: 9e6 + i, i < 100) or from ``seed`` when given;
    ``video``: an MP4 per trial. ``privileged`` (a diagnostic, never a run's canonical
    evaluation): ``positions`` (the policy reads the simulator's positions instead of its
    perception's) or ``leaf`` (the analytic collision leaf on the true obstacles joins its tree).
    ``collision_leaf=perceived``: the collision leaf on spheres of ``perceived_radius`` m at the
    run's perceived positions (with ``policy=zero|oracle``: the classical floor on a run's
    perception). ``archive``: a test-scene evaluation also copies its result files into
    docs/data/ (:mod:`rmpl.archive`)."""

    policy: str = "learned"
    trials: int = 50
    scenes: str = "validation"
    seed: int | None = None
    obstacle_counts: tuple[int, ...] | None = None
    video: bool = False
    record: bool = False
    privileged: str = "none"
    collision_leaf: str = "none"
    perceived_radius: float = 0.06
    archive: bool = True

    def __post_init__(self):
        if self.policy not in POLICIES:
            raise UsageError(f"policy={self.policy}; allowed: {', '.join(POLICIES)}")
        if not _is_int(self.trials) or self.trials <= 0:
            raise UsageError(f"eval.trials={self.trials!r} must be a positive integer")
        _choice("eval.scenes", self.scenes, tuple(SCENES))
        if self.seed is not None and (not _is_int(self.seed) or self.seed < 0):
            raise UsageError(f"eval.seed={self.seed!r} must be null or a non-negative integer")
        if self.scenes == "test" and self.seed is None and self.trials > TEST_SCENES:
            raise UsageError(
                f"eval.trials={self.trials}: the test scenes are {TEST_SCENES} "
                f"(eval.scenes=test, seeds 9e6 + i, i < {TEST_SCENES})"
            )
        if self.obstacle_counts is not None:
            from rmpl.env.task import MAX_OBSTACLES

            counts = self.obstacle_counts
            if not counts or any(not _is_int(n) or not 0 <= n <= MAX_OBSTACLES for n in counts):
                raise UsageError(
                    f"eval.obstacle_counts={list(counts)!r} must be null or a list of integers "
                    f"in 0..{MAX_OBSTACLES}"
                )
        _flag("eval.video", self.video)
        _flag("eval.archive", self.archive)
        _flag("record", self.record)
        _choice("eval.privileged", self.privileged, PRIVILEGED)
        _choice("eval.collision_leaf", self.collision_leaf, COLLISION_LEAVES)
        if self.collision_leaf == "perceived":
            _metres("eval.perceived_radius", self.perceived_radius, positive=True)
            if self.policy not in ("learned", "zero", "oracle"):
                raise UsageError(
                    "eval.collision_leaf=perceived needs policy=learned, zero or oracle"
                )
            if self.privileged == "leaf":
                raise UsageError(
                    "eval.privileged=leaf and eval.collision_leaf=perceived: the tree has one "
                    "collision leaf (on the true or on the perceived obstacles); choose one"
                )
        if self.privileged == "positions" and self.policy != "learned":
            raise UsageError(
                f"eval.privileged=positions needs policy=learned (policy={self.policy} reads "
                "no perception)"
            )
        if self.privileged == "leaf" and self.policy == "oracle":
            raise UsageError(
                "eval.privileged=leaf: policy=oracle has the collision leaf on the true "
                "obstacles already"
            )

    @property
    def first_scene(self) -> int:
        """The first scene seed (``seed``, else the start of ``scenes``)."""
        return int(self.seed) if self.seed is not None else SCENES[self.scenes]

    @classmethod
    def from_cfg(cls, cfg) -> EvalSettings:
        e = dict(_container(cfg.eval))
        _check_keys(cls, e, "eval", ignore=())
        counts = e.pop("obstacle_counts", None)
        return cls(
            policy=cfg.get("policy", "learned"),
            record=bool(cfg.get("record", False)),
            obstacle_counts=None if counts is None else tuple(counts),
            **{k: v for k, v in e.items() if k not in ("policy", "record")},
        )


def check_config(cfg) -> None:
    """Decode every typed setting of ``cfg`` (what a job's entry point will build), so that a bad
    one stops a command before Hydra launches any job (:func:`rmpl.config.precheck`)."""
    RunSettings.from_cfg(cfg)
    task_config(cfg.env, pixels=False)
    ObsSettings.from_cfg(cfg)
    RmpSettings.from_cfg(cfg)
    VisionSettings.from_cfg(cfg)
    EvalSettings.from_cfg(cfg)
    CollectorSettings.from_cfg(cfg)
