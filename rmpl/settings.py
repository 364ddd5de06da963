"""Typed settings, decoded once from the Hydra config by the entry points (train, eval, pretrain).

Every builder below the entry points takes these objects (or plain arguments), never ``cfg``:

    task_config(env, pixels)        rmpl.env.TaskConfig from the ``env`` group
    CollectorSettings               collector.num_envs, collector.backend

Bad values raise :class:`rmpl.errors.UsageError` with one line naming the setting (the entry
points turn it into ``error: ...`` and exit code 2).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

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
