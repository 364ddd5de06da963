"""The envs that the RL loop of ``rmpl.train`` steps: one, or N in lock-step (``collector.num_envs``).

The loop (:func:`rmpl.train.run_rl`) always steps a batch of envs as one tensordict of batch size
``[N]``, ``N >= 1``, through the same four calls, whichever batch this module gives it::

    td = envs.reset()                          all N envs
    td = envs.step(td)                         N envs step ("next" filled; no automatic reset)
    td = envs.reset_done(step_mdp(td), done)   the envs whose episode ended start a new one
    envs.new_stats(i, td[i]) / envs.result(i, stats)   the episode record of env i

:class:`LocalEnv` (``N = 1``): the trainer's own env (``Trainer.env``, this process; the one the
demonstrations ran on) seen as a batch of one. Its RNG streams are the run's and checkpointed with
it, and it resets only after the episode's bookkeeping (checkpoints included), so a run killed after
a checkpoint and resumed is the uninterrupted run (``exact_resume``). Episode records read its base
env (float64-exact); training episodes can be recorded (``trainer.record_every``).

:class:`WorkerEnvs` (``N > 1``): a TorchRL ``ParallelEnv`` (``collector.backend=parallel``: one
worker process per env, spawned) or ``SerialEnv`` (``collector.backend=serial``: all in this
process) of N :func:`rmpl.stack.make_stack` envs (:func:`make_batched_env`, from a picklable
``functools.partial`` of :func:`make_worker_env`); env ``i`` is seeded with ``1000 * (seed + 1) + i``
(:func:`env_seeds`). The stack is always built on the CPU; the actor may live on ``device``.
Episode records come from the tensordicts (:class:`EnvView`: start and goal from the reset
observation, the obstacles from the last one, body names from this process's env, which has the
same model), so those fields are float32-exact rather than float64-exact.

Resume with N > 1: checkpoints still land after an episode end (the episode count crossing a
multiple of ``trainer.checkpoint_every``) or at the end of the budget, but the other N - 1 envs
are then in the middle of an episode. A resumed run does not restore them: it builds fresh envs
seeded from the checkpoint's episode count (:func:`env_seeds`), so in-flight episodes restart
(their transitions already in the replay stay there; their n-step windows, at most ``n_step - 1``
transitions per env, and their episode records are lost). A resumed N > 1 run is therefore
deterministic given its checkpoint but does not reproduce the uninterrupted run, unlike N = 1
(``exact_resume = False``: the loop stops at the budget instead of finishing the episodes in
flight).

Nothing here reads the run's config; :mod:`rmpl.train` passes what it decoded.
"""

from __future__ import annotations

import numpy as np
from tensordict import LazyStackedTensorDict, TensorDictBase

from rmpl.settings import MAX_ENVS

OU_KEYS = ("_ou_prev_noise", "_ou_steps")  # the OU exploration's state in the tensordict


def env_seeds(seed: int, n: int, episode: int = 0) -> list[int]:
    """Scene seeds of the N envs: ``1000 * (seed + 1) + i`` at the start of RL.

    They never equal the seed of the trainer's own env (``seed``, demonstrations) or of another
    run's envs (``seed' != seed``), and stay below the evaluation scenes (5e6 and up) for
    ``seed < 4999``. A run resumed at episode ``E > 0`` draws fresh seeds from
    ``SeedSequence([seed, i, E])`` (below 1e6), so it does not replay the scenes of its start.
    """
    if episode == 0:
        return [MAX_ENVS * (seed + 1) + i for i in range(n)]
    return [
        int(np.random.SeedSequence([seed, i, episode]).generate_state(1)[0]) % 1_000_000
        for i in range(n)
    ]


def make_worker_env(task, *, seed: int, **stack_kw):
    """One env of the batch (module level, so a spawned worker can unpickle it): the trainer's
    ``make_stack`` arguments (``Trainer.stack_kw``), always on the CPU."""
    from rmpl.stack import make_stack

    return make_stack(task, seed=seed, device="cpu", **stack_kw)


def make_batched_env(make_env, seeds: list[int], backend: str = "parallel", threads: int = 1):
    """``ParallelEnv`` or ``SerialEnv`` of ``len(seeds)`` envs ``make_env(seed=s)``, on the CPU.

    ``make_env``: a picklable callable (a ``functools.partial`` of :func:`make_worker_env`); a
    vision run hands its loaded (frozen) VAE to every env, so with ``parallel`` each worker holds
    its own copy of the encoder. ``threads``: torch threads of the workers (the run's).
    """
    from torchrl.envs import ParallelEnv, SerialEnv

    # One env is built in this process for the specs. Not a TorchRL EnvCreator: in TorchRL 0.15
    # its own kwargs override the per-worker ones (and get_env_metadata refuses per-worker
    # kwargs), so every worker would get the same seed.
    kwargs = [{"seed": s} for s in seeds]
    if backend == "serial":
        return SerialEnv(len(seeds), make_env, create_env_kwargs=kwargs)
    return ParallelEnv(
        len(seeds),
        make_env,
        create_env_kwargs=kwargs,
        num_threads=int(threads),  # TorchRL's default (N + 1) would override `threads`
        num_sub_threads=1,
    )


class LocalEnv:
    """The trainer's own env as a batch of one (module docstring): ``[1]``-shaped tensordicts.

    ``recordable``: training episodes can be recorded (:class:`rmpl.viz.EpisodeRecorder` reads the
    env of this process). :meth:`close` leaves the env open: it is the trainer's.
    """

    n = 1
    exact_resume = True
    recordable = True

    def __init__(self, env):
        from rmpl.rollout import base_env_of

        self.env = env
        self.base = base_env_of(env)
        spec = env.action_spec
        self.action_spec = spec.expand(1, *spec.shape)

    # a lazy stack of one: ``td[0]`` is the env's own tensordict (no copy); a dense
    # ``unsqueeze(0)`` / ``squeeze(0)`` per step costs about 0.3 ms, 20 % of a state env step
    def reset(self) -> TensorDictBase:
        return LazyStackedTensorDict.lazy_stack([self.env.reset()], 0)

    def step(self, td: TensorDictBase) -> TensorDictBase:
        return LazyStackedTensorDict.lazy_stack([self.env.step(td[0])], 0)

    def reset_done(self, td: TensorDictBase, done: list[bool]) -> TensorDictBase:
        return self.reset() if done[0] else td

    def new_stats(self, i: int, td: TensorDictBase):
        from rmpl.rollout import EpisodeStats

        stats = EpisodeStats(self.base, need_geometry=False)
        stats.start(td)
        return stats

    def result(self, i: int, stats) -> dict:
        return stats.result()

    def close(self) -> None:
        pass


class WorkerEnvs:
    """N envs of a TorchRL ``ParallelEnv`` / ``SerialEnv`` (:func:`make_batched_env`), with one
    :class:`EnvView` each for the episode records; :meth:`close` shuts the workers down."""

    exact_resume = False
    recordable = False

    def __init__(self, env, task_cfg, body_name: str):
        self.env = env
        self.n = int(env.batch_size[0])
        self.action_spec = env.action_spec
        self.views = [EnvView(task_cfg, body_name) for _ in range(self.n)]

    def reset(self) -> TensorDictBase:
        return self.env.reset()

    def step(self, td: TensorDictBase) -> TensorDictBase:
        return self.env.step(td)

    def reset_done(self, td: TensorDictBase, done: list[bool]) -> TensorDictBase:
        """Reset the envs whose ``done`` is set in ``td`` (after ``step_mdp``): TorchRL's partial
        reset; the others keep their state."""
        return self.env.maybe_reset(td) if any(done) else td

    def new_stats(self, i: int, td: TensorDictBase):
        return new_stats(self.views[i], td)

    def result(self, i: int, stats) -> dict:
        return episode_result(self.views[i], stats)

    def close(self) -> None:
        self.env.close(raise_if_closed=False)


class EnvView:
    """What :class:`rmpl.rollout.EpisodeStats` reads of a base env, for an env in another process.

    ``task.cfg`` is the run's ``TaskConfig``; ``task.start_pos`` / ``goal_pos`` are set from the
    reset observation (:meth:`start`), ``task.active_obstacles`` from the last observation of the
    episode (:meth:`finish`); ``body_name`` is the local env's (same model).
    """

    class _Task:
        def __init__(self, task_cfg):
            self.cfg = task_cfg  # what EpisodeStats reads as ``task.cfg``
            self.start_pos = self.goal_pos = np.zeros(3)
            self.active_obstacles: list = []

    def __init__(self, task_cfg, body_name):
        self.task = self._Task(task_cfg)
        self.body_name = body_name

    def start(self, td: TensorDictBase) -> None:
        self.task.start_pos = td["ee_pos"].cpu().numpy().astype(np.float64)
        self.task.goal_pos = td["goal_pos"].cpu().numpy().astype(np.float64)

    def finish(self, last: TensorDictBase) -> None:
        from rmpl.env.scene import SHAPES
        from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES

        slots = last["obstacles"].cpu().numpy().astype(np.float64)
        slots = slots.reshape(MAX_OBSTACLES, OBSTACLE_FEATURES)
        self.task.active_obstacles = [
            (SHAPES[int(np.argmax(s[7:10]))], s[1:4].copy(), s[4:7].copy())
            for s in slots
            if s[0] > 0.5
        ]


def new_stats(view: EnvView, td: TensorDictBase):
    from rmpl.rollout import EpisodeStats

    view.start(td)
    stats = EpisodeStats(view, need_geometry=False)
    stats.start(td)
    return stats


def episode_result(view: EnvView, stats) -> dict:
    view.finish(stats.last)
    return stats.result()


def reset_ou_state(td: TensorDictBase, done: list[bool]) -> None:
    """A new episode starts with fresh OU noise (zeros), as with a freshly reset env."""
    for k in OU_KEYS:
        if k in td.keys():
            for i, d in enumerate(done):
                if d:
                    td[k][i] = 0


__all__ = [
    "EnvView", "LocalEnv", "WorkerEnvs", "env_seeds", "episode_result", "make_batched_env",
    "make_worker_env", "new_stats", "reset_ou_state",
]  # fmt: skip
