"""``python -m rmpl.train experiment=NAME [seed=0..4] [key=value ...]``: residual TD3 + PER.

The composition root of training: it reads the Hydra config, calls the builders with explicit
arguments and runs one visible loop, :func:`run_rl`, over a batch of ``N = collector.num_envs``
envs (N = 1: the trainer's own env as a batch of one; :mod:`rmpl.parallel`)::

    td = policy_explore(td)                  "action" = residual a in [-1, 1]^(N x 7) (+ noise)
    td = envs.step(td)                       RMPflow -> qdd -> computed torque -> MuJoCo, N envs
    replay.extend(n_step[i](select(td[i])))  one n-step accumulator per env, one replay
    updater.train_step(replay)               update_rounds(step, N, every) * algo.utd updates
    episode ends: records, logs, evaluation, checkpoint (rmpl.books); then those envs reset

The update-to-data ratio is the same for every N (``algo.utd`` updates every
``algo.update_every`` env steps, counted over all envs). An explicit loop rather than a TorchRL
collector: it makes checkpoints land on episode boundaries, and with N = 1 the env resets only
after them, so a resumed run continues exactly as an uninterrupted one (RNG states, replay with
priorities, optimisers, exploration schedule and counters are all in the checkpoint); the last
episode runs to its end past ``trainer.total_steps``. With N > 1 (a TorchRL ``ParallelEnv`` or
``SerialEnv``) the run stops at the budget and a resume restarts the episodes in flight (it is
not exact). Demonstrations, DAgger and evaluations stay on the trainer's own env.

Run directory (``outputs/train/<name>/<overrides>`` or ``sweeps/<name>/<overrides>``)::

    config.yaml  episodes.jsonl  evals.jsonl  logs/ (TorchRL CSV logger)  checkpoint.pt
    best.pt  replay/  recordings/  vae.json (vision)  finished
    extended_from.json (``trainer.extend_from``: the run it continues, :func:`extend_run`)
"""

from __future__ import annotations

import json
import random
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from rmpl.books import Books
from rmpl.checkpoint import (
    clear_logs,
    extend_run,
    load_checkpoint,
    rng_state,
    set_rng_state,
    truncate_logs,
)
from rmpl.config import hydra_app
from rmpl.errors import UsageError
from rmpl.memory import NStep, update_rounds
from rmpl.settings import (
    CollectorSettings,
    EvalSettings,
    ObsSettings,
    Reading,
    RmpSettings,
    RunSettings,
    VisionSettings,
    task_config,
)
from rmpl.timing import PhaseClock, format_timing, host
from rmpl.train_settings import AlgoSettings, TrainerSettings

REPLAY_KEYS = [
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "truncated"),
]


# --------------------------------------------------------------------------- config checks
def check_train_config(cfg: DictConfig) -> dict:
    """Every setting of a training run, checked, and the one combination no single group can
    check; the settings (:func:`run_settings`)."""
    st = run_settings(cfg)
    if st["algo"].update_path == "torchrl" and st["obs"].critic == "privileged":
        raise UsageError(
            "algo.update_path=torchrl cannot train obs.critic=privileged (TorchRL's TD3Loss gives "
            "the critic only the actor's observation); use algo.update_path=fast"
        )
    return st


def run_settings(cfg: DictConfig) -> dict:
    """The typed settings of a training run (:mod:`rmpl.settings`, :mod:`rmpl.train_settings`),
    each checked: ``run``, ``algo``, ``trainer``, ``collector``, ``obs``, ``rmp``, ``eval`` (its
    periodic evaluations: the validation scenes) and, for images, ``vision``."""
    run = RunSettings.from_cfg(cfg)
    if run.device.startswith("cuda") and not torch.cuda.is_available():
        raise UsageError(
            f"device={run.device} but no CUDA device is available here; use device=cpu"
        )
    obs = ObsSettings.from_cfg(cfg)
    ev = EvalSettings.from_cfg(cfg)
    if ev.scenes == "test":
        raise UsageError(
            "eval.scenes=test gives a run's final number only (python -m rmpl.eval); the "
            "periodic evaluations of training use the validation scenes (docs/protocol.md)"
        )
    vision = VisionSettings.from_cfg(cfg) if obs.kind == "vision" else None
    return {
        "run": run, "algo": AlgoSettings.from_dict(cfg.algo),
        "trainer": TrainerSettings.from_dict(cfg.trainer),
        "collector": CollectorSettings.from_cfg(cfg), "obs": obs, "rmp": RmpSettings.from_cfg(cfg),
        "eval": ev, "vision": vision,
    }  # fmt: skip


# --------------------------------------------------------------------------- the run
class ReplayWriter:
    """n-step transitions of N envs into the run's one replay (one :class:`NStep` per env).

    Each env's transitions have the same keys, shapes and dtypes. The replay is written in blocks
    (a PER extend costs ~1-3 ms whatever its size): once 16 are pending, and on ``force`` (every
    episode end, so checkpoints, written there, hold every transition; the end of the budget).
    """

    def __init__(self, tr: Trainer, n: int):
        a = tr.algo
        self.tr = tr
        self.nsteps = [NStep(a.n_step, a.gamma) for _ in range(n)]
        self.pending: list[TensorDictBase] = []

    def push(self, i: int, td: TensorDictBase, demo_action: torch.Tensor | None) -> None:
        """Env ``i``'s transition ``td`` (unbatched); ``demo_action``: its teacher label."""
        tr = self.tr
        t = td.select(*tr.replay_keys).clone()  # a batched env may reuse its buffers
        if tr.bc:
            t["is_demo"] = torch.tensor([demo_action is not None])
            t["demo_action"] = (td["action"] if demo_action is None else demo_action).clone()
        self.pending += [r.select(*tr.keys) for r in self.nsteps[i].push(t)]

    def flush(self, force: bool) -> None:
        if self.pending and (force or len(self.pending) >= 16):
            self.tr.replay.extend(torch.stack(self.pending).to(self.tr.device))
            self.pending = []


class Trainer:
    """Everything a run holds, built from the run's typed settings (:func:`run_settings`,
    decoded here once from ``cfg``; nothing below reads ``cfg``)."""

    def __init__(self, cfg: DictConfig, run_dir: Path):
        from rmpl.agent import make_actor, make_critic, make_exploration
        from rmpl.loss import TD3Updater, make_td3_loss
        from rmpl.memory import make_replay
        from rmpl.stack import make_stack
        from rmpl.td3_fast import FastTD3Updater

        self.run_dir = run_dir
        self.config = OmegaConf.to_container(cfg, resolve=True)  # kept in every checkpoint
        st = run_settings(cfg)  # decoded once; what the builders below take
        self.obs, self.rmp, self.run = st["obs"], st["rmp"], st["run"]
        self.algo, self.T, self.collector = st["algo"], st["trainer"], st["collector"]
        self.device, seed = self.run.device, self.run.seed
        self.eval_seed = st["eval"].first_scene  # the periodic evaluations' scenes
        torch.manual_seed(seed)
        np.random.seed(seed)
        random.seed(seed)
        vision = self.obs.kind == "vision"
        self.task = task_config(cfg.env, pixels=vision)
        self.vae, self.vae_info = (None, None)
        if vision:
            from rmpl.pretrain import ensure_vae

            self.vae, self.vae_info = ensure_vae(
                self.task, st["vision"], self.rmp, checkpoint=self.obs.vae_checkpoint,
                progress=self.T.progress,
            )  # fmt: skip
        self.readout = None
        if self.obs.readout:
            from rmpl.perception.readout import readout_counts, resolve_readout

            counts = readout_counts(self.task.num_obstacles, self.task.min_obstacles)
            self.readout, self.vae_info["readout"] = resolve_readout(
                self.vae_info["path"], self.vae, counts, self.task.num_obstacles
            )
        if vision:
            (run_dir / "vae.json").write_text(json.dumps(self.vae_info, indent=2))
        # what every env of this run is built from (also the batched envs of rmpl.parallel):
        # the actor trains on obs.readout_train (obs.training())
        self.stack_kw = dict(
            rmp=self.rmp, obs=self.obs, reading=self.obs.training(), vae=self.vae,
            readout=self.readout,
        )  # fmt: skip
        self.env = make_stack(self.task, seed=seed, device=self.device, **self.stack_kw)
        # the periodic evaluations read the readout of every image (obs.deploy is rmpl.eval's)
        eval_kw = dict(self.stack_kw, reading=Reading())
        self.eval_env = make_stack(self.task, seed=self.eval_seed, device=self.device, **eval_kw)
        obs_spec = self.env.observation_spec["observation"]
        act_spec = self.env.action_spec
        a = self.algo
        self.actor = make_actor(obs_spec, act_spec, hidden=a.actor_hidden).to(self.device)
        # an asymmetric critic (obs.critic=privileged, vision) reads the privileged state
        self.critic_key = (
            "critic_observation"
            if "critic_observation" in self.env.observation_spec.keys()
            else "observation"
        )
        critic = make_critic(
            self.env.observation_spec, act_spec, hidden=a.critic_hidden, obs_key=self.critic_key,
        ).to(self.device)  # fmt: skip
        self.explore = make_exploration(
            self.actor, act_spec, sigma_init=a.sigma_init, sigma_end=a.sigma_end,
            annealing_num_steps=a.sigma_anneal_steps, noise=a.noise,
        )  # fmt: skip
        loss = make_td3_loss(
            self.actor,
            critic,
            act_spec,
            gamma=a.gamma,
            policy_noise=a.policy_noise,
            noise_clip=a.noise_clip,
        )
        # algo.update_path: the same TD3 update, hand-written (fast) or on TorchRL's TD3Loss
        updater = FastTD3Updater if a.update_path == "fast" else TD3Updater
        self.updater = updater(
            loss, lr_actor=a.lr, lr_critic=a.lr_critic, policy_delay=a.policy_delay, tau=a.tau,
            bc_weight=a.bc_weight, actor_l2=a.actor_l2, normalize_q=a.normalize_q,
            fused=self.device == "cpu" or None, matmul_precision=a.matmul_precision,
        )  # fmt: skip
        self.critic = critic
        self.replay = make_replay(
            capacity=a.replay_size, prioritized=a.prioritized, alpha=a.alpha, beta=a.beta,
            batch_size=a.batch_size, device=self.device,
        )  # fmt: skip
        self.beta_schedule = a.beta_schedule
        self.replay_keys = list(REPLAY_KEYS)
        if self.critic_key != "observation":
            self.replay_keys += [self.critic_key, ("next", self.critic_key)]
        self.keys = self.replay_keys + ["steps_to_next_obs"]
        self.bc = a.bc_weight > 0
        if self.bc:
            self.keys += ["is_demo", "demo_action"]
        self.step = 0
        self.rl_start = 0  # env steps taken before RL (demonstrations, DAgger)
        self.episode = 0
        self.best_success = -1.0
        self.clock = PhaseClock()  # time per phase of the loop (rmpl.timing)
        self.next_eval = self.T.eval_every
        self.recorder = None

    # ------------------------------------------------------------------ state
    def state(self) -> dict:
        return {
            "step": self.step,
            "rl_start": self.rl_start,
            "episode": self.episode,
            "best_success": self.best_success,
            "next_eval": self.next_eval,
            "actor": self.actor.state_dict(),
            "updater": self.updater.state_dict(),
            "explore": self.explore.state_dict(),
            "rng": rng_state(self.env),
            "config": self.config,
            "obs_dim": int(self.env.observation_spec["observation"].shape[-1]),
            "vae": self.vae_info,
            "timing": self.clock.totals(),
        }

    def restore(self, s: dict) -> None:
        self.step, self.episode = s["step"], s["episode"]
        self.rl_start = s.get("rl_start", 0)
        self.best_success, self.next_eval = s["best_success"], s["next_eval"]
        self.clock = PhaseClock(s.get("timing"))
        self.updater.load_state_dict(s["updater"])
        self.explore.load_state_dict(s["explore"])
        if s.get("replay_dir"):
            rdir = self.run_dir / s["replay_dir"]
            if not (rdir / "storage").is_dir():
                raise UsageError(
                    f"checkpoint {self.run_dir / 'checkpoint.pt'} needs its replay folder {rdir}, "
                    "which is missing; move the run dir aside to start over"
                )
            self.replay.loads(rdir)
        set_rng_state(self.env, s["rng"])

    def anneal_per_beta(self) -> None:
        """Set PER's beta for the current step (``algo.beta_schedule``; no-op when fixed)."""
        if self.beta_schedule is not None:
            from rmpl.memory import anneal_beta

            b0, b1, n = self.beta_schedule
            anneal_beta(self.replay, self.step - self.rl_start, n, beta0=b0, beta1=b1)

    # ------------------------------------------------------------------ pieces of the loop
    def _store(self, td: TensorDictBase, demo_action: torch.Tensor | None) -> None:
        """A transition of the trainer's own env outside the RL loop (demonstrations, DAgger),
        through the loop's :class:`ReplayWriter` (one env)."""
        if getattr(self, "_writer", None) is None:
            self._writer = ReplayWriter(self, 1)
        self._writer.push(0, td, demo_action)
        self._writer.flush(force=bool(td["next", "done"]))

    def run_demos(self, logger, bar) -> None:
        """Seed the replay with noisy demonstrator episodes (trainer.demo_steps) and BC-pretrain.

        With ``trainer.dagger_rounds = R > 0``, R rounds of DAgger follow (Ross et al. 2011):
        the cloned actor (plus noise 0.1) acts for ``trainer.dagger_steps`` steps (default
        ``demo_steps / 2``), every visited state is labelled with the demonstrator's action, and
        BC runs again on all labels. ``trainer.critic_warmup_updates`` critic-only TD3 updates
        then fit Q to the demonstration data before the actor follows it. Every env step taken
        here counts towards ``trainer.total_steps`` (the budget is the whole run's).

        Returns the number of env steps taken.
        """
        b = self.T.demo_budget()
        n, n_bc, n_dagger = b["demo_steps"], b["bc_updates"], b["dagger_steps"]
        if n <= 0 or self.step > 0:
            return 0
        demo = self.demonstrator()
        bar.set_description("demos")
        steps, eps = self._demo_rollouts(demo, None, n, noise=0.2)
        total = steps
        logger.log_scalar("demo/success_rate", float(np.mean(eps)), step=0)
        bar.write(f"demos: {steps} steps, {len(eps)} episodes, success {np.mean(eps):.0%}")
        self.bc_pretrain(n_bc)
        for r in range(b["dagger_rounds"]):
            bar.set_description(f"dagger {r + 1}")
            steps, eps = self._demo_rollouts(demo, self.actor, n_dagger, noise=0.1)
            total += steps
            logger.log_scalar("demo/dagger_actor_success", float(np.mean(eps)), step=total)
            bar.write(
                f"dagger round {r + 1}: {steps} relabelled steps, actor success {np.mean(eps):.0%}"
            )
            self.bc_pretrain(n_bc)
        n_warm = b["critic_warmup_updates"]
        if n_warm > 0:
            bar.set_description("critic warm-up")
            for _ in range(n_warm):
                self.updater.train_step(self.replay, actor=False)
        bar.set_description("train")
        return total

    def demonstrator(self):
        """The residual demonstrator named by ``trainer.demonstrator`` (built once)."""
        if getattr(self, "_demo", None) is None:
            if self.T.demonstrator == "oracle":
                from rmpl.demo import OracleResidual

                self._demo = OracleResidual(self.rmp.as_dict())
            else:  # heuristic (checked by TrainerSettings)
                from rmpl.heuristic import HeuristicResidual

                self._demo = HeuristicResidual(action_scale=self.rmp.action_scale)
        return self._demo

    def _demo_rollouts(self, demo, actor, n: int, noise: float) -> tuple[int, list[bool]]:
        """Episodes acted by ``actor`` (or by ``demo`` if None) + noise, labelled by ``demo``."""
        steps, eps = 0, []
        while steps < n:
            td = self.env.reset()
            while True:
                with torch.no_grad():
                    label = demo(td.select(*demo.in_keys))["action"]
                    act = label if actor is None else actor(td.clone())["action"]
                td["action"] = (act + noise * torch.randn_like(act)).clamp(-1, 1)
                td = self.env.step(td)
                self._store(td, label)
                steps += 1
                if bool(td["next", "done"]):
                    eps.append(td["next", "info", "success"].item())
                    break
                td = step_mdp(td)
        return steps, eps

    def bc_pretrain(self, n: int) -> None:
        """Behaviour cloning of the actor on the demonstrations: min mean_i m_i |pi(s_i) - a_i^demo|^2."""
        if n <= 0 or not self.bc:
            return
        opt = self.updater.actor_optim
        bs = self.T.bc_batch_size or self.algo.batch_size
        from rmpl.memory import sample_batch

        for _ in range(n):
            b = sample_batch(self.replay, bs)
            m = b["is_demo"].float().view(-1)
            pred = self.actor(b.select("observation").clone())["action"]
            loss = (((pred - b["demo_action"]) ** 2).mean(-1) * m).sum() / m.sum().clamp(min=1.0)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()

    def evaluate(self) -> dict:
        """Deterministic actor on the fixed scenes ``eval.seed + i``; the first one is recorded."""
        from rmpl.rollout import run_episode, summarize

        n, seed0 = self.T.eval_episodes, self.eval_seed
        trials = []
        for i in range(n):
            rec = None
            if i == 0 and self.T.record_eval:
                from rmpl.viz import EpisodeRecorder

                path = (
                    self.run_dir / "recordings" / f"eval_step{self.step:08d}_scene{seed0 + i}.rrd"
                )
                rec = EpisodeRecorder(
                    path,
                    self.eval_env,
                    vae=self.vae,
                    meta={"step": self.step, "scene_seed": seed0 + i},
                )
            r = run_episode(
                self.eval_env,
                self.actor,
                seed0 + i,
                geometry=False,
                on_step=rec.step if rec else None,
            )
            if rec is not None:
                rec.finish(r)
            trials.append(r)
        return {"step": self.step, "episode": self.episode, **summarize(trials)}


def train(cfg: DictConfig, run_dir: Path) -> dict | None:
    """Train (or resume, or skip when finished) the run in ``run_dir``."""
    from torchrl.record.loggers import get_logger
    from tqdm import tqdm

    st = check_train_config(cfg)
    run, T = st["run"], st["trainer"]
    run_dir.mkdir(parents=True, exist_ok=True)
    if (run_dir / "finished").exists():
        print(f"[rmpl.train] {run_dir} is finished; nothing to do (delete it to retrain)")
        return json.loads((run_dir / "finished").read_text() or "{}")
    torch.set_num_threads(run.threads)
    ckpt_path = run_dir / "checkpoint.pt"
    src = T.extend_from
    if src and not ckpt_path.exists():  # once copied, a rerun resumes like any other
        step = extend_run(Path(src), run_dir, OmegaConf.to_container(cfg, resolve=True))
        print(f"[rmpl.train] extending {src} from step {step} to {T.total_steps}")
    resume = load_checkpoint(ckpt_path) if ckpt_path.exists() else None
    tr = Trainer(cfg, run_dir)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    if resume is not None:
        tr.restore(resume)
        every = T.eval_every
        if resume["config"].get("trainer", {}).get("eval_every", every) != every:
            tr.next_eval = tr.step + every  # an extension with a new interval starts it now
        truncate_logs(run_dir, tr.episode, tr.step)
        print(f"[rmpl.train] resumed {run_dir} at step {tr.step}, episode {tr.episode}")
    else:
        clear_logs(run_dir)
    logger = get_logger("csv", logger_name=str(run_dir), experiment_name="logs")
    if cfg.logger.backend == "tensorboard":
        try:
            logger = get_logger("tensorboard", logger_name=str(run_dir), experiment_name="tb")
        except Exception as e:  # noqa: BLE001
            print(f"[rmpl.train] tensorboard unavailable ({e}); logging CSV")
    total = T.total_steps
    bar = tqdm(
        total=total, initial=tr.step, disable=not T.progress, dynamic_ncols=True, desc="train"
    )
    tr.clock.restart()  # set-up (env, VAE, buffers) is not charged to a phase
    if tr.step == 0 and T.demos:
        demo_steps = tr.run_demos(logger, bar)
        tr.step += demo_steps
        tr.rl_start = tr.step
        tr.next_eval = tr.step + T.eval_every
        bar.update(demo_steps)
        ev = tr.evaluate()
        ev["after"] = "demos+bc_pretrain"
        with (run_dir / "evals.jsonl").open("a") as f:
            f.write(json.dumps(ev) + "\n")
        bar.write(
            f"[eval after BC pre-training] success {ev['success_rate']:.0%} collide {ev['collision_rate']:.0%}"
        )
        tr.clock.lap("demos")
    books = Books(tr, logger, bar, total_steps=total, eval_every=T.eval_every,
                  checkpoint_every=T.checkpoint_every)  # fmt: skip
    if tr.step < total:
        run_rl(tr, books)
    books.close()
    timing = tr.clock.summary(tr.step)
    bar.write("[rmpl.train] time per phase (rmpl/timing.py):\n" + format_timing(timing))
    summary = {
        "step": tr.step,
        "episode": tr.episode,
        "best_success": tr.best_success,
        "timing": timing,
        "host": {**host(), "threads": run.threads, "device": run.device},
    }
    (run_dir / "finished").write_text(json.dumps(summary))
    return summary


# --------------------------------------------------------------------------- the RL loop
def run_rl(tr: Trainer, books: Books) -> None:
    """The RL phase of :func:`train` up to ``trainer.total_steps``: TD3 on ``collector.num_envs``
    envs (module docstring). One env: the trainer's own (:class:`rmpl.parallel.LocalEnv`); N > 1:
    N fresh worker envs seeded by :func:`rmpl.parallel.env_seeds`, closed again at the end."""
    import functools

    from rmpl.parallel import LocalEnv, WorkerEnvs, env_seeds, make_batched_env, make_worker_env
    from rmpl.rollout import base_env_of

    n = tr.collector.num_envs
    if n == 1:
        envs = LocalEnv(tr.env)
    else:
        make = functools.partial(make_worker_env, tr.task, **tr.stack_kw)
        seeds = env_seeds(tr.run.seed, n, tr.episode)
        batched = make_batched_env(make, seeds, tr.collector.backend, threads=tr.run.threads)
        envs = WorkerEnvs(batched, tr.task, base_env_of(tr.env).body_name)
    try:
        _rl_loop(tr, books, envs)
    finally:
        envs.close()


def _rl_loop(tr: Trainer, books: Books, envs) -> None:
    """Act, step, store, update, and the bookkeeping of every episode end, for a batch ``envs``
    of N >= 1 (:class:`rmpl.parallel.LocalEnv` or :class:`rmpl.parallel.WorkerEnvs`)."""
    from rmpl.parallel import reset_ou_state

    A, T = tr.algo, tr.T
    n, total = envs.n, T.total_steps
    utd, every = A.utd, A.update_every
    # algo.q_weight_ramp: env steps over which w_Q of the actor loss goes 0 -> 1 from the first
    # RL step (tr.rl_start, after the demonstrations; checkpointed, so resume reproduces it)
    q_ramp = A.ramp_steps
    # trainer.label_online: the demonstrator labels every RL transition too, so the BC term
    # (algo.bc_weight) pulls towards it on the policy's own states (DAgger inside TD3)
    label_online = T.label_online and tr.bc
    record = T.record_every or 0
    if record and not envs.recordable:
        books.bar.write(
            "[rmpl.train] collector.num_envs > 1: training episodes are not recorded "
            "(trainer.record_every); evaluations still are"
        )
        record = 0
    writer = ReplayWriter(tr, n)

    def start(i: int, td_i: TensorDictBase):
        """Env i's episode begins (episode index ``tr.episode`` when there is one env)."""
        stats = envs.new_stats(i, td_i)
        rec = None
        if record and tr.episode % record == 0:
            from rmpl.viz import EpisodeRecorder

            path = tr.run_dir / "recordings" / f"train_ep{tr.episode:06d}.rrd"
            meta = {"episode": tr.episode, "step": tr.step}
            rec = EpisodeRecorder(path, envs.env, vae=tr.vae, meta=meta)
            rec.start(td_i)
        return stats, rec

    td = envs.reset()
    books.t0, books.s0 = time.time(), tr.step  # perf/*: without the workers' start-up
    stats, recs = map(list, zip(*(start(i, td[i]) for i in range(n))))
    q_start: list[float | None] = [None] * n
    tr.clock.lap("reset")
    while True:
        with torch.no_grad():
            label = None
            if label_online:
                demo = tr.demonstrator()
                label = demo(td.select(*demo.in_keys))["action"]
            tr.clock.lap("label")
            if tr.step < T.warmup_steps:
                td["action"] = envs.action_spec.rand()
            else:
                with set_exploration_type(ExplorationType.RANDOM):
                    td = _explore(tr, td)
            if None in q_start:  # Q_1(s_0, a_0) of each new episode
                q = _q_values(tr, td)
                q_start = [float(q[i]) if v is None else v for i, v in enumerate(q_start)]
        tr.clock.lap("act")
        td = envs.step(td)
        tr.clock.lap("env")
        tr.step += n
        tr.explore.step(n)
        books.bar.update(n)
        done = td["next", "done"].reshape(n).tolist()
        for i in range(n):
            ti = td[i]
            stats[i].step(ti)
            if recs[i] is not None:
                recs[i].step(ti)
            writer.push(i, ti, None if label is None else label[i])
        # the budget is spent; with exact resume (one env) the episode in flight ends first, so
        # the last checkpoint lies on an episode boundary (trainer.extend_from goes on exactly)
        end = tr.step >= total and (all(done) or not envs.exact_resume)
        writer.flush(force=any(done) or end)
        tr.clock.lap("store")
        tr.anneal_per_beta()
        if tr.step >= T.warmup_steps and len(tr.replay) >= A.batch_size:
            if q_ramp > 0:  # the value term of the actor loss comes in linearly
                tr.updater.q_weight = min(1.0, (tr.step - tr.rl_start) / q_ramp)
            for _ in range(update_rounds(tr.step, n, every) * utd):
                books.losses = tr.updater.train_step(tr.replay)
                books.updates += 1
        tr.clock.lap("update")
        first = tr.episode
        for i in (i for i in range(n) if done[i]):
            result = envs.result(i, stats[i])
            result.update(
                episode=tr.episode, step=tr.step, q_start=q_start[i], sigma=tr.explore.sigma
            )
            if recs[i] is not None:
                recs[i].finish(result)
            books.episode(result)
        if any(done) or end:
            tr.clock.lap("books")
            books.after_episodes(first)  # evaluation and checkpoint when due, before any reset
        tr.clock.lap("books")
        if end:
            return
        td = step_mdp(td)
        tr.clock.lap("store")
        if any(done):
            td = envs.reset_done(td, done)
            reset_ou_state(td, done)
            for i in (i for i in range(n) if done[i]):
                stats[i], recs[i] = start(i, td[i])
                q_start[i] = None
            tr.clock.lap("reset")


def _on_device(tr: Trainer, td: TensorDictBase, keys) -> TensorDictBase:
    """The entries ``keys`` of ``td`` on the run's device (worker envs live on the CPU)."""
    dev = torch.device(tr.device)
    sub = td.select(*[k for k in keys if k in td.keys()])
    return sub if sub.get(keys[0]).device == dev else sub.to(dev)


def _q_values(tr: Trainer, td: TensorDictBase) -> torch.Tensor:
    """Q_1(s_i, a_i) of the trained critic for every env of the batch (CPU, shape [N]; the loss
    module holds the critics' parameters)."""
    lm = tr.updater.loss
    sub = _on_device(tr, td, (tr.critic_key, "action")).clone()
    with torch.no_grad(), lm.qvalue_network_params[0].to_module(lm.qvalue_network):
        out = lm.qvalue_network(sub)
    return out["state_action_value"].reshape(-1).cpu()


def _explore(tr: Trainer, td: TensorDictBase) -> TensorDictBase:
    """The exploration policy on the batch, on the run's device; the action (and OU state)
    comes back to the envs' device."""
    from rmpl.parallel import OU_KEYS

    here = td.get("observation").device
    if here == torch.device(tr.device):
        return tr.explore(td)
    out = tr.explore(_on_device(tr, td, ("observation", *OU_KEYS)))
    for k in ("action", *OU_KEYS):
        if k in out.keys():
            td.set(k, out.get(k).to(here))
    return td


main = hydra_app(train, "train")

if __name__ == "__main__":
    main()
