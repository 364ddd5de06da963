"""Typed settings of the learner and of the training run, decoded once by :mod:`rmpl.train`::

    AlgoSettings      TD3 + PER: networks, optimiser, targets, noise, replay, loss terms (algo.*)
    TrainerSettings   the budget, the teacher phases, evaluations, checkpoints, logs  (trainer.*)

The companions of :mod:`rmpl.settings` (the env, the observation, the RMP tree, the VAE, an
evaluation): each ``from_dict(group)`` checks its values and raises :class:`rmpl.errors.UsageError`
with one line naming the setting (the entry points print it and exit with code 2); an unknown
key of either group is an error too. conf/algo/td3.yaml and conf/trainer/default.yaml say what
every setting means; the dataclass defaults are what a config without the key means.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from rmpl.errors import UsageError
from rmpl.settings import _check_keys, _choice, _container, _flag, _is_int, _is_number

NOISES = ("gaussian", "ou")
UPDATE_PATHS = ("fast", "torchrl")  # rmpl.td3_fast or TorchRL's TD3Loss (rmpl.loss)
PRECISIONS = ("ieee", "bf16")
DEMONSTRATORS = ("oracle", "heuristic")  # rmpl.demo.OracleResidual, rmpl.heuristic


def _positive_int(where: str, v) -> None:
    if not _is_int(v) or v <= 0:
        raise UsageError(f"{where}={v!r} must be a positive integer")


def _unit(where: str, v, also: str = "") -> None:
    if not _is_number(v) or not 0 <= v <= 1:
        raise UsageError(f"{where}={v!r} must be a number in [0, 1]{also}")


def _decoded(cls, node, where: str) -> dict:
    """The group ``node`` as constructor arguments of ``cls``: keys checked, lists as tuples."""
    d = _container(node or {})
    _check_keys(cls, d, where)
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


@dataclass(frozen=True)
class AlgoSettings:
    """TD3 with prioritized replay (``algo.*``, conf/algo/td3.yaml: the paper's Appendix A.2)."""

    actor_hidden: tuple[int, ...] = (100, 100)
    critic_hidden: tuple[int, ...] = (500, 500)
    lr: float = 1e-3
    lr_critic: float = 1e-3
    batch_size: int = 64
    gamma: float = 0.99
    tau: float = 0.005
    policy_noise: float = 0.2
    noise_clip: float = 0.5
    policy_delay: int = 2
    noise: str = "gaussian"
    sigma_init: float = 0.5
    sigma_end: float = 0.3
    sigma_anneal_steps: int = 100000
    replay_size: int = 300000
    prioritized: bool = True
    alpha: float = 0.6
    beta: float = 0.4
    beta_end: float | None = None
    beta_anneal_steps: int = 100000
    n_step: int = 1
    utd: int = 1
    update_every: int = 1
    bc_weight: float = 0.0
    actor_l2: float = 0.0
    normalize_q: bool = False
    q_weight_ramp: int | None = 0
    update_path: str = "fast"
    matmul_precision: str = "ieee"

    def __post_init__(self):
        for name in ("batch_size", "replay_size", "n_step", "utd", "update_every", "policy_delay",
                     "sigma_anneal_steps"):  # fmt: skip
            _positive_int(f"algo.{name}", getattr(self, name))
        for name in ("actor_hidden", "critic_hidden"):
            v = getattr(self, name)
            if not (isinstance(v, tuple) and v and all(_is_int(h) and h > 0 for h in v)):
                raise UsageError(f"algo.{name}={v!r} must be a list of positive integers")
        for name in ("lr", "lr_critic"):
            v = getattr(self, name)
            if not (_is_number(v) and v > 0):
                raise UsageError(f"algo.{name}={v!r} must be a positive number")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type == "float" and not _is_number(v):
                raise UsageError(f"algo.{f.name}={v!r} must be a number")
        _choice("algo.noise", self.noise, NOISES)
        _choice("algo.matmul_precision", self.matmul_precision, PRECISIONS)
        _choice("algo.update_path", self.update_path, UPDATE_PATHS)
        for name in ("prioritized", "normalize_q"):
            _flag(f"algo.{name}", getattr(self, name))
        _unit("algo.beta", self.beta)
        if self.beta_end is not None:  # PER's beta annealed (beta_schedule)
            _unit("algo.beta_end", self.beta_end, " (or null: fixed beta)")
            if not self.prioritized:
                raise UsageError(f"algo.beta_end={self.beta_end} needs algo.prioritized=true")
            _positive_int("algo.beta_anneal_steps", self.beta_anneal_steps)
        ramp = self.q_weight_ramp
        if ramp is not None and (not _is_int(ramp) or ramp < 0):
            raise UsageError(f"algo.q_weight_ramp={ramp!r} must be a non-negative integer")

    @classmethod
    def from_dict(cls, d) -> AlgoSettings:
        """From the ``algo`` group (a config node or a dict)."""
        return cls(**_decoded(cls, d, "algo"))

    @property
    def beta_schedule(self) -> tuple[float, float, int] | None:
        """``(beta0, beta1, steps)`` of PER's importance-sampling exponent, or ``None`` when it
        stays at ``algo.beta`` (the default, ``algo.beta_end=null``). Set, ``beta`` goes linearly
        from ``algo.beta`` to ``algo.beta_end`` over ``algo.beta_anneal_steps`` env steps counted
        from the first RL step (Schaul et al. 2016 anneal it to 1; :func:`rmpl.memory.anneal_beta`).
        Like the exploration schedule it does not depend on ``trainer.total_steps``, so extending
        a run is the same training as one longer run."""
        if self.beta_end is None:
            return None
        return float(self.beta), float(self.beta_end), int(self.beta_anneal_steps)

    @property
    def ramp_steps(self) -> int:
        """Env steps over which the actor's -Q term comes in (0: at full weight from the start)."""
        return int(self.q_weight_ramp or 0)


@dataclass(frozen=True)
class TrainerSettings:
    """The run (``trainer.*``, conf/trainer/default.yaml; the recipes set the teacher phases)."""

    total_steps: int = 100000
    warmup_steps: int = 2000
    demo_steps: int = 0
    demonstrator: str = "oracle"
    bc_pretrain_updates: int = 0
    dagger_rounds: int | None = 0
    dagger_steps: int | None = None
    bc_batch_size: int | None = None
    label_online: bool = False
    critic_warmup_updates: int | None = 0
    demo_cap: int | None = None
    bc_cap: int | None = None
    eval_every: int = 10000
    eval_episodes: int = 20
    checkpoint_every: int = 20
    record_every: int | None = 200
    record_eval: bool = True
    progress: bool = True
    extend_from: str | None = None

    def __post_init__(self):
        for name in ("total_steps", "eval_every", "eval_episodes", "checkpoint_every"):
            _positive_int(f"trainer.{name}", getattr(self, name))
        for name in ("warmup_steps", "demo_steps", "bc_pretrain_updates"):
            v = getattr(self, name)
            if not _is_int(v) or v < 0:
                raise UsageError(f"trainer.{name}={v!r} must be a non-negative integer")
        for name in ("dagger_steps", "bc_batch_size", "critic_warmup_updates", "dagger_rounds",
                     "demo_cap", "bc_cap", "record_every"):  # fmt: skip
            v = getattr(self, name)
            if v is not None and (not _is_int(v) or v < 0):
                raise UsageError(f"trainer.{name}={v!r} must be a non-negative integer (or null)")
        _choice("trainer.demonstrator", self.demonstrator, DEMONSTRATORS)
        for name in ("label_online", "record_eval", "progress"):
            _flag(f"trainer.{name}", getattr(self, name))

    @classmethod
    def from_dict(cls, d) -> TrainerSettings:
        """From the ``trainer`` group (a config node or a dict)."""
        d = _decoded(cls, d, "trainer")
        if d.get("extend_from") is not None:
            d["extend_from"] = str(d["extend_from"])
        return cls(**d)

    @property
    def demos(self) -> bool:
        """Whether the run starts with the teacher phases (``demo_steps`` > 0, not capped to 0)."""
        return self.demo_steps > 0 and self.demo_cap != 0

    def demo_budget(self) -> dict:
        """What :meth:`rmpl.train.Trainer.run_demos` does, ``debug=smoke``'s caps (``demo_cap``,
        ``bc_cap``) applied: ``demo_steps`` teacher steps, then ``dagger_rounds`` rounds of
        ``dagger_steps`` (default ``demo_steps // 2``), ``bc_updates`` BC updates after each, and
        ``critic_warmup_updates`` critic-only updates (counts per phase; a rollout may overshoot
        its step count to finish its last episode)."""

        def cap(v, c):
            return v if c is None else min(v, c)

        n = cap(self.demo_steps, self.demo_cap)
        return {
            "demo_steps": n,
            "dagger_rounds": int(self.dagger_rounds or 0),
            "dagger_steps": cap(int(self.dagger_steps or max(n // 2, 1)), self.demo_cap),
            "bc_updates": cap(self.bc_pretrain_updates, self.bc_cap),
            "critic_warmup_updates": cap(int(self.critic_warmup_updates or 0), self.bc_cap),
        }
