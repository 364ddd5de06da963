"""Several envs per run: the TD3 phase of ``rmpl.train`` on a batch of envs (``collector.num_envs``).

With ``collector.num_envs = N > 1`` the RL phase steps N copies of the env stack in lock-step as
one batched tensordict of batch size [N]::

    td = policy_explore(td)                      actions for all N envs at once ([N, 7])
    td, td_ = env.step_and_maybe_reset(td)       N envs step; the ones that are done reset
    for i: replay.extend(n_step[i](select(td[i])))  one n-step accumulator per env, one replay
    update_rounds(step, N, every) * algo.utd updates   the single env's ratio, utd / update_every

``env`` is a TorchRL ``ParallelEnv`` (``collector.backend=parallel``: one worker process per
env, spawned) or ``SerialEnv`` (``collector.backend=serial``: all in this process) of N
:func:`rmpl.stack.make_stack` envs (a picklable ``functools.partial``, see
:func:`make_batched_env`); env ``i`` is seeded with
``1000 * (seed + 1) + i`` (:func:`env_seeds`). The stack is always built on the CPU; the actor
may live on ``device`` and its batch is cast there and back.

What stays on the single env of the trainer (``Trainer.env``, this process): demonstrations,
BC, DAgger and the critic warm-up; evaluations use ``Trainer.eval_env`` as with one env.

The per-episode records of ``episodes.jsonl`` come from :class:`rmpl.rollout.EpisodeStats`
over the tensordicts of each env; what it would read from the base env (which lives in a worker)
comes from the tensordicts too (:class:`EnvView`: start and goal from the reset observation,
the obstacles from the last one, body names from this process's env, which has the same model),
so those fields are float32-exact rather than float64-exact.

Resume: checkpoints still land after an episode end (the episode count crossing a multiple of
``trainer.checkpoint_every``) or at the end of the budget, but the other N - 1 envs are then in
the middle of an episode. A resumed run does not restore them: it builds fresh envs seeded from
the checkpoint's episode count (:func:`env_seeds`), so in-flight episodes restart (their
transitions already in the replay stay there; their n-step windows, at most ``n_step - 1``
transitions per env, and their episode records are lost). A resumed N > 1 run is therefore
deterministic given its checkpoint but does not reproduce the uninterrupted run, unlike N = 1.
"""

from __future__ import annotations

import functools
import time

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rmpl.memory import update_rounds
from rmpl.settings import MAX_ENVS, check_collector_config

OU_KEYS = ("_ou_prev_noise", "_ou_steps")


def env_seeds(seed: int, n: int, episode: int = 0) -> list[int]:
    """Scene seeds of the N envs: ``1000 * (seed + 1) + i`` at the start of RL.

    They never equal the seed of the trainer's own env (``seed``, demonstrations) or of another
    run's envs (``seed' != seed``), and stay below the evaluation scenes (``eval.seed`` = 1e6)
    for ``seed < 999``. A run resumed at episode ``E > 0`` draws fresh seeds from
    ``SeedSequence([seed, i, E])`` (below 1e6 too), so it does not replay the scenes of its start.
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


def make_batched_env(tr, seeds: list[int], backend: str = "parallel"):
    """``ParallelEnv`` or ``SerialEnv`` of ``len(seeds)`` stacks like ``tr.env``, on the CPU.

    A vision run hands its loaded (frozen) VAE to every env, so with ``parallel`` each worker
    holds its own copy of the encoder.
    """
    from torchrl.envs import ParallelEnv, SerialEnv

    cfg = tr.cfg
    # A functools.partial of a module-level function: picklable as is (spawned workers), one
    # env built in this process for the specs. Not a TorchRL EnvCreator: in TorchRL 0.15 its
    # own kwargs override the per-worker ones (and get_env_metadata refuses per-worker kwargs),
    # so every worker would get the same seed.
    fn = functools.partial(make_worker_env, tr.task, **tr.stack_kw)
    kwargs = [{"seed": s} for s in seeds]
    if backend == "serial":
        return SerialEnv(len(seeds), fn, create_env_kwargs=kwargs)
    return ParallelEnv(
        len(seeds),
        fn,
        create_env_kwargs=kwargs,
        num_threads=int(cfg.threads),  # TorchRL's default (N + 1) would override `threads`
        num_sub_threads=1,
    )


class EnvView:
    """What :class:`rmpl.rollout.EpisodeStats` reads of a base env, for an env in another process.

    ``task.cfg`` is the run's ``TaskConfig``; ``task.start_pos`` / ``goal_pos`` are set from the
    reset observation (:meth:`start`), ``task.active_obstacles`` from the last observation of the
    episode (:meth:`finish`); ``body_name`` is the local env's (same model).
    """

    class _Task:
        def __init__(self, cfg):
            self.cfg = cfg
            self.start_pos = self.goal_pos = np.zeros(3)
            self.active_obstacles: list = []

    def __init__(self, task_cfg, body_name):
        self.task = self._Task(task_cfg)
        self.body_name = body_name

    def start(self, td: TensorDictBase) -> None:
        self.task.start_pos = td["ee_pos"].numpy().astype(np.float64)
        self.task.goal_pos = td["goal_pos"].numpy().astype(np.float64)

    def finish(self, last: TensorDictBase) -> None:
        from rmpl.env.scene import SHAPES
        from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES

        slots = last["obstacles"].numpy().astype(np.float64)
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


def _on_device(tr, td: TensorDictBase, keys) -> TensorDictBase:
    dev = torch.device(tr.cfg.device)
    sub = td.select(*[k for k in keys if k in td.keys()])
    return sub if dev.type == "cpu" else sub.to(dev)


def q_values(tr, td: TensorDictBase) -> torch.Tensor:
    """Q_1(s_i, a_i) of the critic for every env of the batch (CPU, shape [N])."""
    lm = tr.updater.loss
    sub = _on_device(tr, td, (tr.critic_key, "action")).clone()
    with torch.no_grad(), lm.qvalue_network_params[0].to_module(lm.qvalue_network):
        out = lm.qvalue_network(sub)
    return out["state_action_value"].reshape(-1).cpu()


def explore(tr, td: TensorDictBase) -> TensorDictBase:
    """The exploration policy on the batch; the action (and OU state) comes back to the CPU."""
    if torch.device(tr.cfg.device).type == "cpu":
        return tr.explore(td)
    out = tr.explore(_on_device(tr, td, ("observation", *OU_KEYS)))
    for k in ("action", *OU_KEYS):
        if k in out.keys():
            td.set(k, out.get(k).cpu())
    return td


class BatchedStore:
    """``Trainer._store`` for N envs: one NStep accumulator per env, one shared replay.

    The transitions are those of the single env (same keys, shapes and dtypes); the replay is
    written in blocks of >= 16 and whenever an episode ended or the budget is spent (:meth:`flush`).
    """

    def __init__(self, tr, n: int):
        from rmpl.memory import NStep

        self.tr, self.keys = tr, tr.replay_keys
        a = tr.cfg.algo
        self.nsteps = [NStep(a.n_step, a.gamma) for _ in range(n)]
        self.pending: list[TensorDictBase] = []

    def push(self, i: int, td: TensorDictBase, demo_action: torch.Tensor | None) -> None:
        tr = self.tr
        t = td.select(*self.keys).clone()  # the batched env may reuse its buffers
        if tr.bc:
            t["is_demo"] = torch.tensor([demo_action is not None])
            t["demo_action"] = (
                demo_action.clone() if demo_action is not None else td["action"].clone()
            )
        self.pending += [r.select(*tr.keys) for r in self.nsteps[i].push(t)]

    def flush(self, force: bool) -> None:
        if self.pending and (force or len(self.pending) >= 16):
            self.tr.replay.extend(torch.stack(self.pending).to(self.tr.cfg.device))
            self.pending = []


def run_batched(tr, books, *, label_online: bool, q_ramp: int) -> None:
    """The TD3 phase of :func:`rmpl.train.train` on ``collector.num_envs`` envs (module docstring).

    ``books`` is the train loop's bookkeeping (``rmpl.train._Books``): episode records, logs,
    evaluations, checkpoints and the kill hook of the tests, the same as with one env.
    """
    from rmpl.rollout import base_env_of

    cfg, T = tr.cfg, tr.cfg.trainer
    n = check_collector_config(cfg)
    total, utd = T.total_steps, int(cfg.algo.utd)
    update_every = int(cfg.algo.get("update_every", 1))
    backend = cfg.collector.get("backend", "parallel")
    if T.record_every:
        books.bar.write(
            "[rmpl.train] collector.num_envs > 1: training episodes are not recorded "
            "(trainer.record_every); evaluations still are"
        )
    env = make_batched_env(tr, env_seeds(int(cfg.seed), n, tr.episode), backend)
    try:
        body_name = base_env_of(tr.env).body_name
        views = [EnvView(tr.task, body_name) for _ in range(n)]
        store = BatchedStore(tr, n)
        a_spec = env.action_spec
        td = env.reset()
        books.t0, books.s0 = time.time(), tr.step  # perf/*: without the workers' start-up
        tr.clock.lap("reset")
        stats = [new_stats(views[i], td[i]) for i in range(n)]
        fresh = [True] * n
        q_start: list[float | None] = [None] * n
        while tr.step < total:
            with torch.no_grad():
                label = None
                if label_online:
                    demo = tr.demonstrator()
                    label = demo(td.select(*demo.in_keys))["action"]
                tr.clock.lap("label")
                if tr.step < T.warmup_steps:
                    td["action"] = a_spec.rand()
                else:
                    with set_exploration_type(ExplorationType.RANDOM):
                        td = explore(tr, td)
                if any(fresh):
                    q = q_values(tr, td)
                    for i in range(n):
                        if fresh[i]:
                            q_start[i], fresh[i] = float(q[i]), False
            tr.clock.lap("act")
            td, td_next = env.step_and_maybe_reset(td)
            tr.clock.lap("env")
            tr.step += n
            tr.explore.step(n)
            books.bar.update(n)
            done = td["next", "done"].reshape(n).tolist()
            for i in range(n):
                ti = td[i]
                stats[i].step(ti)
                store.push(i, ti, label[i] if label is not None else None)
            store.flush(force=any(done) or tr.step >= total)
            tr.clock.lap("store")
            tr.anneal_per_beta()
            if tr.step >= T.warmup_steps and len(tr.replay) >= cfg.algo.batch_size:
                if q_ramp > 0:
                    tr.updater.q_weight = min(1.0, (tr.step - tr.rl_start) / q_ramp)
                for _ in range(update_rounds(tr.step, n, update_every) * utd):
                    books.losses = tr.updater.train_step(tr.replay)
                    books.updates += 1
            tr.clock.lap("update")
            first = tr.episode
            for i in range(n):
                if not done[i]:
                    continue
                result = episode_result(views[i], stats[i])
                result.update(
                    episode=tr.episode, step=tr.step, q_start=q_start[i], sigma=tr.explore.sigma
                )
                books.episode(result)
                for k in OU_KEYS:  # a new episode starts with fresh OU noise, as with one env
                    if k in td_next.keys():
                        td_next[k][i] = 0
                stats[i] = new_stats(views[i], td_next[i])
                fresh[i] = True
            if any(done) or tr.step >= total:
                tr.clock.lap("books")
                books.after_episodes(first)
            tr.clock.lap("books")
            td = td_next
    finally:
        env.close(raise_if_closed=False)
