"""Training-throughput benchmark: one full TD3 update and the projected sweep cost.

A "full update" is what :meth:`rmpl.loss.TD3Updater.train_step` does: sample 64 transitions from
the prioritized replay (300 000 capacity), the critic step, the delayed actor step (every 2nd
call), the Polyak target update, and writing ``|delta|`` back as priorities. Sizes are the
paper's (actor 2x100 Tanh, critic 2x500 ReLU, action 7) with a 60-wide observation.

Variants, timed in the same run, interleaved: ``torchrl`` (:class:`rmpl.loss.TD3Updater`:
TorchRL's ``TD3Loss`` + ``SoftUpdate``, ``algo.update_path=torchrl``), ``fast``
(:class:`rmpl.td3_fast.FastTD3Updater`, fp32, ``algo.update_path=fast``, the default) and ``bf16``
(the fast path with bfloat16 matrix-product inputs, opt-in). ``td3_speedup_vs_torchrl`` (target
>= 1.3) is why :mod:`rmpl.td3_fast` exists at all: below it, it would go and training would
run on TorchRL's loss alone.

``td3_update_gemm_floor_ms``: the update's matrix-product FLOPs (:func:`update_flops`, from the
layer shapes) divided by the measured rate of its largest product (``critic_gemm_gflops``): what
the fp32 update would cost if nothing but its products ran, at that rate.
``td3_update_non_gemm_ms`` is the rest of the CPU time (sampling, priorities, Adam, the
element-wise kernels, Python).

``td3_update_aged_ms``: the same fp32 update after 3000 further updates without flush-to-zero
(``critic_adam_subnormal_frac``: the share of the critics' Adam first moments that have decayed
into subnormal floats by then, rmpl.loss "Subnormal floats"), timed with flush-to-zero (the
default); ``td3_update_aged_subnormal_cpu_ms``: that state without it
(``TD3Updater(flush_denormal=False)``). ``--checkpoint PATH`` (a ``checkpoint.pt`` of a real run)
adds the same pair, ``ckpt_*``, in that run's saved networks and Adam state, on random batches.

Timing: blocks of ``policy_delay`` consecutive updates (so the actor share is exact), one thread;
the value is the median over blocks of the wall time per update. Other processes share this
machine's two cores, so the thread CPU time per update (``*_cpu_ms``, the time the update
actually ran) is reported alongside; the two differ when the core was contended.

``td3_update_after_env_cpu_ms``: the aged update when each one follows a step of the image
stack (render + encoder evict the critics from the 2 MB L2; measured about 25 % dearer on a 2-core host).

``projected_sweep_A_min`` (Experiment A as the training issue states it: RPL and VL x 5 seeds =
10 runs x ``steps_per_run`` steps, image observations, one update per step, 2 cores; target 90
min) adds measured CPU times: one step of the image training stack (``rmpl.stack.make_stack``:
env + 64x64 render + RMPflow transform + the beta-VAE encoder transform, zero residual), the
exploration policy's forward, one oracle-residual label (the recipe labels every step,
``trainer.label_online``) and one fast update in the aged state after an env step
(``td3_update_after_env_cpu_ms``; ``td3_update_aged_cpu_ms`` where the image stack is missing).
That is the RL phase alone: ``projected_sweep_A_rl_min``. ``projected_sweep_A_state_min``: the same with the
privileged-state stack and without the label.

``projected_sweep_A_min`` (target 90 min) is the whole of each run as ``conf/`` sets it
(:func:`recipe_budget`, :func:`projected_run_minutes`): the demonstration and DAgger steps
(acted and labelled), the BC updates (``bc_update_cpu_ms``), the critic warm-up
(``td3_critic_update_cpu_ms``), the RL steps and the periodic evaluations, every evaluation
episode counted at the full horizon (an upper bound, reached by VL). Per run:
``projected_run_rpl_single_cpu_min`` / ``projected_run_vl_single_cpu_min``; the sweep is 5 of
each on 2 cores, perfectly packed, with the VAE already pretrained (about 7 min on its own
when it is not). Replay writes, n-step bookkeeping and logging are not counted; in real image runs on
a 2-core host they (``store``, ``books``, ``checkpoint``) were about 3 % of the CPU time.
"""

from __future__ import annotations

import statistics
import time

import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Unbounded

from rmpl.agent import make_actor, make_critic, make_exploration
from rmpl.bench import Metric
from rmpl.loss import TD3Updater, make_td3_loss
from rmpl.memory import make_replay
from rmpl.td3_fast import FastTD3Updater

TARGET_UPDATE_MS = 4.0
MIN_SPEEDUP = 1.3  # the fast path stays only while it is at least this much faster than TorchRL's


def _filled_replay(n: int, obs_dim: int, act_dim: int, capacity: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    rb = make_replay(capacity=capacity, prioritized=True, batch_size=64)
    data = TensorDict(
        {
            "observation": torch.randn(n, obs_dim, generator=g),
            "action": torch.rand(n, act_dim, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(n, obs_dim, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.rand(n, 1, generator=g) < 0.01,
            },
        },
        batch_size=[n],
    )
    rb.extend(data)
    return rb


def make_updater(
    obs_dim: int = 60, act_dim: int = 7, fast: bool = True, seed: int = 0, **kwargs
) -> TD3Updater:
    """TD3 updater with the paper's sizes on a flat observation of ``obs_dim``: the fast one
    (:class:`rmpl.td3_fast.FastTD3Updater`) or, with ``fast=False``, TorchRL's."""
    torch.manual_seed(seed)
    obs_spec = Unbounded(shape=(obs_dim,))
    act_spec = Bounded(-1.0, 1.0, (act_dim,))
    loss = make_td3_loss(make_actor(obs_spec, act_spec), make_critic(obs_spec, act_spec), act_spec)
    return (FastTD3Updater if fast else TD3Updater)(loss, **kwargs)


def time_updates(updater: TD3Updater, replay, blocks: int, warmup: int = 10) -> tuple[float, float]:
    """Median (wall ms, thread-CPU ms) per full update over ``blocks`` blocks of policy_delay."""
    k = updater.policy_delay
    for _ in range(warmup * k):
        updater.train_step(replay)
    wall, cpu = [], []
    for _ in range(blocks):
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        for _ in range(k):
            updater.train_step(replay)
        wall.append((time.perf_counter_ns() - t0) / 1e6 / k)
        cpu.append((time.thread_time_ns() - c0) / 1e6 / k)
    return statistics.median(wall), statistics.median(cpu)


def _step_times(env, steps: int, policy=None) -> tuple[float, float, float | None]:
    """Median (wall ms, thread-CPU ms) of ``env.step`` with a zero action, and the median CPU ms
    of ``policy`` on the current observation if given."""
    td = env.reset()
    zero = torch.zeros(env.action_spec.shape)
    wall, cpu, pol = [], [], []
    for _ in range(steps):
        if policy is not None:
            c0 = time.thread_time_ns()
            policy(td.select("observation").clone())
            pol.append((time.thread_time_ns() - c0) / 1e6)
        td["action"] = zero
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        out = env.step(td)
        wall.append((time.perf_counter_ns() - t0) / 1e6)
        cpu.append((time.thread_time_ns() - c0) / 1e6)
        nxt = out["next"]
        td = env.reset() if bool(nxt["done"].any()) else nxt
    env.close()
    return (
        statistics.median(wall),
        statistics.median(cpu),
        (statistics.median(pol) if pol else None),
    )


def env_step_ms(steps: int = 200, **overrides) -> tuple[float, float] | None:
    """Median (wall ms, CPU ms) of one base ``rmpl.env.make_env`` step, or None if unavailable."""
    try:
        from rmpl.env import make_env

        return _step_times(make_env(**overrides), steps)[:2]
    except Exception:  # the env is optional here: no number rather than an invented one
        return None


def _stack(pixels: bool):
    from rmpl.env import TaskConfig
    from rmpl.settings import ObsSettings
    from rmpl.stack import make_stack

    vae = None
    if pixels:
        from rmpl.vision.vae import BetaVAE

        vae = BetaVAE(image_size=64, latent_dim=32).eval()
    obs = ObsSettings(kind="vision" if pixels else "state")
    return make_stack(TaskConfig(pixels=pixels), rmp={"baseline": True}, obs=obs, vae=vae)


def update_after_env_ms(updater: TD3Updater, replay, steps: int = 200) -> float | None:
    """Median thread-CPU ms of one full update when each follows one step of the image training
    stack (render + encoder + RMPflow + physics), as in an image run; None if the stack is not
    available here. Back-to-back updates (:func:`time_updates`) find the critics' weights and
    Adam state still in the core's 2 MB L2; after an env step they do not."""
    try:
        env = _stack(True)
    except Exception:  # optional, as above
        return None
    td = env.reset()
    zero = torch.zeros(env.action_spec.shape)
    cpu = []
    for _ in range(steps):
        td["action"] = zero
        out = env.step(td)["next"]
        td = env.reset() if bool(out["done"].any()) else out
        c0 = time.thread_time_ns()
        updater.train_step(replay)
        cpu.append((time.thread_time_ns() - c0) / 1e6)
    env.close()
    return statistics.median(cpu)


def stack_step_ms(steps: int = 200, pixels: bool = False) -> tuple[float, float, float] | None:
    """(wall ms, CPU ms) of one step of the training stack (``rmpl.stack.make_stack``: base env
    + RMPflow transform + observation; zero residual) and the CPU ms of the exploration policy
    on its observation; None if the stack is not available here. ``pixels``: the image
    observation of ``rpl_single`` (64x64 render + the frozen beta-VAE encoder transform, latent
    32, untrained weights: the cost does not depend on them) instead of the privileged state."""
    try:
        env = _stack(pixels)
        obs_spec = env.observation_spec["observation"]
        actor = make_actor(obs_spec, env.action_spec)
        return _step_times(env, steps, make_exploration(actor, env.action_spec))
    except Exception:  # optional, as above
        return None


def label_ms(n: int = 100) -> float | None:
    """Median CPU ms of one oracle-residual label (``rmpl.demo.OracleResidual``, the recipe's
    ``trainer.label_online`` teacher) on states of a one-obstacle scene; None if unavailable."""
    try:
        from rmpl.demo import OracleResidual
        from rmpl.env import TaskConfig
        from rmpl.settings import ObsSettings
        from rmpl.stack import make_stack

        obs = ObsSettings(kind="state")
        env = make_stack(TaskConfig(pixels=False), rmp={"baseline": True}, obs=obs)
        teacher = OracleResidual({"baseline": True, "action_scale": 1.0})
        td = env.reset()
        cpu = []
        for _ in range(n):
            c0 = time.thread_time_ns()
            a = teacher(td.select(*teacher.in_keys))["action"]
            cpu.append((time.thread_time_ns() - c0) / 1e6)
            td["action"] = a
            out = env.step(td)["next"]
            td = env.reset() if bool(out["done"].any()) else out
        env.close()
        return statistics.median(cpu)
    except Exception:  # optional, as above
        return None


def subnormal_fraction(updater: TD3Updater) -> float:
    """Fraction of the critics' Adam first-moment entries that are subnormal (0 < |m| < 2^-126)."""
    tiny = torch.finfo(torch.float32).tiny
    n = sub = 0
    for p in updater._critic_params:
        m = updater.critic_optim.state[p]["exp_avg"]
        sub += int(((m != 0) & (m.abs() < tiny)).sum())
        n += m.numel()
    return sub / max(n, 1)


def update_flops(updater: FastTD3Updater, batch: int = 64) -> float:
    """Matrix-product FLOPs of one full fast-path update, averaged over ``policy_delay`` calls.

    Counted from the layer shapes (``2 m n k`` per product), as :meth:`FastTD3Updater._step`
    runs them: every call, the target actor and the K target critics forward, the K online
    critics forward, and their backward (weight products for every layer, input products for
    the hidden ones: the last layer's is a broadcast multiply); every ``policy_delay``-th call,
    the actor forward, ``Q_1`` forward, its input products down to the action columns, and the
    actor's backward."""
    b = batch
    crit = [tuple(w.shape) for w, _ in updater._critic_layers]  # (K, out, in)
    act = [tuple(w.shape) for w, _ in updater._actor_layers]  # (out, in)
    twin = sum(2 * b * k * o * i for k, o, i in crit)
    twin_input = sum(2 * b * k * o * i for k, o, i in crit[1:-1])
    mlp = sum(2 * b * o * i for o, i in act)
    q1 = sum(2 * b * o * i for _, o, i in crit)
    q1_input = sum(2 * b * o * i for _, o, i in crit[1:]) + 2 * b * crit[0][1] * act[-1][0]
    actor_back = mlp + sum(2 * b * o * i for o, i in act[1:])
    critic_step = mlp + 2 * twin + twin + twin_input
    actor_step = mlp + q1 + q1_input + actor_back
    return critic_step + actor_step / updater.policy_delay


def gemm_gflops(k: int = 2, batch: int = 64, hidden: int = 500, reps: int = 200) -> float:
    """Measured rate (GFLOP/s, one thread, median) of the update's dominant product: the K
    stacked critics' hidden layer, ``baddbmm`` of (K, batch, hidden) by (K, hidden, hidden)."""
    g = torch.Generator().manual_seed(0)
    h = torch.randn(k, batch, hidden, generator=g)
    w = torch.randn(k, hidden, hidden, generator=g)
    bias = torch.randn(k, 1, hidden, generator=g)
    for _ in range(20):
        torch.baddbmm(bias, h, w.transpose(1, 2))
    times = []
    for _ in range(reps):
        c0 = time.thread_time_ns()
        torch.baddbmm(bias, h, w.transpose(1, 2))
        times.append(time.thread_time_ns() - c0)
    return 2 * k * batch * hidden * hidden / statistics.median(times)  # FLOP per ns = GFLOP/s


def projected_sweep_minutes(
    env_ms: float, update_ms: float, runs: int = 10, steps_per_run: int = 100_000, cores: int = 2
) -> float:
    """``runs * steps_per_run * (env_ms + update_ms) / cores`` in minutes (one update per step)."""
    return runs * steps_per_run * (env_ms + update_ms) / cores / 60_000.0


def recipe_budget(experiment: str = "rpl_single", overrides: tuple[str, ...] = ()) -> dict:
    """The budget of one training run of ``experiment`` as its composed config sets it: env
    steps of the demonstration phase (``demo_steps + dagger_rounds * dagger_steps``, acted and
    labelled, no TD3 update) and of RL, BC / critic-only updates, evaluation episodes."""
    from hydra import compose, initialize_config_dir

    from rmpl.config import CONF_DIR
    from rmpl.train_settings import AlgoSettings, TrainerSettings

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"experiment={experiment}", *overrides])
    T, A = TrainerSettings.from_dict(cfg.trainer), AlgoSettings.from_dict(cfg.algo)
    d = T.demo_budget()
    on = d["demo_steps"] > 0  # no demonstrations: no DAgger, BC or warm-up either
    rounds = d["dagger_rounds"] if on else 0
    demo = (d["demo_steps"] + rounds * d["dagger_steps"]) if on else 0
    rl = T.total_steps - demo
    return {
        "demo_steps": demo,
        "rl_steps": rl,
        "updates_per_step": A.utd / A.update_every,
        "labels": T.label_online,
        "bc_updates": (1 + rounds) * d["bc_updates"] if on else 0,
        "critic_updates": d["critic_warmup_updates"] if on else 0,
        # one evaluation after the demonstrations (when there are any), then every eval_every
        "eval_episodes": T.eval_episodes * ((rl // T.eval_every) + (demo > 0)),
        "horizon": int(cfg.env.horizon),
    }


def projected_run_minutes(b: dict, *, step_ms, label_ms_, update_ms, critic_ms, bc_ms) -> float:
    """CPU minutes of one run of budget ``b`` (:func:`recipe_budget`) from per-item CPU ms::

        demo_steps (step + label) + rl_steps (step + label + updates_per_step update)
        + bc_updates bc + critic_updates critic + eval_episodes horizon step

    Every evaluation episode is counted at the full horizon: an upper bound that Vanilla
    Learning's hovering episodes reach (VL runs of the research log, commit 8aa7a3b) and RPL's successes undercut."""
    lab = label_ms_ if b["labels"] else 0.0
    ms = (
        b["demo_steps"] * (step_ms + label_ms_)
        + b["rl_steps"] * (step_ms + lab + b["updates_per_step"] * update_ms)
        + b["bc_updates"] * bc_ms
        + b["critic_updates"] * critic_ms
        + b["eval_episodes"] * b["horizon"] * step_ms
    )
    return ms / 60_000.0


def critic_update_ms(updater: TD3Updater, replay, n: int = 100) -> float:
    """Median thread-CPU ms of a critic-only update (``train_step(actor=False)``: the critic
    warm-up before RL, ``trainer.critic_warmup_updates``)."""
    cpu = []
    for _ in range(n):
        c0 = time.thread_time_ns()
        updater.train_step(replay, actor=False)
        cpu.append((time.thread_time_ns() - c0) / 1e6)
    return statistics.median(cpu)


def bc_update_ms(obs_dim: int, batch: int = 256, n: int = 100) -> float:
    """Median thread-CPU ms of one behaviour-cloning step of the actor (2x100 Tanh, Adam) on a
    batch of ``batch`` (``Trainer.bc_pretrain``; replay sampling not included)."""
    spec = Unbounded(shape=(obs_dim,))
    actor = make_actor(spec, Bounded(-1.0, 1.0, shape=(7,)))
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    td = TensorDict({"observation": torch.randn(batch, obs_dim)}, batch_size=[batch])
    target = torch.rand(batch, 7) * 2 - 1
    cpu = []
    for _ in range(n):
        c0 = time.thread_time_ns()
        loss = ((actor(td.clone())["action"] - target) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        cpu.append((time.thread_time_ns() - c0) / 1e6)
    return statistics.median(cpu)


def time_with_and_without_flush(updater: TD3Updater, replay, blocks: int):
    """(wall, CPU) ms per update of ``updater``'s current state, first without flush-to-zero,
    then with it (in that order: flushing rewrites the subnormals as zeros)."""
    updater.flush_denormal = False
    sub = time_updates(updater, replay, blocks, warmup=0)
    updater.flush_denormal = True
    return sub, time_updates(updater, replay, blocks, warmup=0)


def updater_from_checkpoint(path) -> FastTD3Updater:
    """A fast updater with the networks and optimiser state of a training checkpoint
    (``checkpoint.pt`` / ``best.pt`` of an ``rmpl.train`` run; the actor and critic must read
    the same observation). Raises ``ValueError`` with one line if the file is not one."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)["updater"]
        loss = state["loss"]
        w_a = loss["actor_network_params.module.layers.0.weight"]
        w_q = loss["qvalue_network_params.module.layers.0.weight"]
        n_act = loss["max_action"].numel()
    except Exception as e:  # any unreadable file: one line, not a traceback
        raise ValueError(f"--checkpoint {path}: not a readable rmpl.train checkpoint ({e})") from e
    if w_q.shape[-1] != w_a.shape[1] + n_act:
        raise ValueError(f"--checkpoint {path}: an asymmetric critic; the bench times one obs")
    up = make_updater(w_a.shape[1], n_act)
    up.load_state_dict(state)
    return up


def run(
    quick: bool = False, steps_per_run: int = 100_000, obs_dim: int = 60, checkpoint=None
) -> dict[str, Metric]:
    torch.set_num_threads(1)
    saved = None if checkpoint is None else updater_from_checkpoint(checkpoint)  # fail first
    blocks = 30 if quick else 150
    replay = _filled_replay(5_000 if quick else 50_000, obs_dim, 7, capacity=300_000)
    variants = {
        "torchrl": make_updater(obs_dim, fast=False),
        "fast": make_updater(obs_dim, fast=True),
        "bf16": make_updater(obs_dim, fast=True, matmul_precision="bf16"),
    }
    # two interleaved passes to even out load from other processes; keep the better median
    res = {k: (float("inf"), float("inf")) for k in variants}
    for warmup in (10, 2):
        for k, up in variants.items():
            wall, cpu = time_updates(up, replay, blocks, warmup=warmup)
            res[k] = (min(res[k][0], wall), min(res[k][1], cpu))
    (ref_wall, ref_cpu), (fast_wall, fast_cpu) = res["torchrl"], res["fast"]
    out = {
        "td3_update_ms": Metric(fast_wall, TARGET_UPDATE_MS, "ms", "max"),
        "td3_update_cpu_ms": Metric(fast_cpu, TARGET_UPDATE_MS, "ms", "max"),
        "td3_update_torchrl_ms": Metric(ref_wall, None, "ms", "max"),
        "td3_update_torchrl_cpu_ms": Metric(ref_cpu, None, "ms", "max"),
        "td3_updates_per_s_torchrl": Metric(1000.0 / ref_wall, None, "1/s", "min"),
        "td3_update_bf16_ms": Metric(res["bf16"][0], TARGET_UPDATE_MS, "ms", "max"),
        "td3_update_bf16_cpu_ms": Metric(res["bf16"][1], TARGET_UPDATE_MS, "ms", "max"),
        "td3_updates_per_s": Metric(1000.0 / fast_wall, 1000.0 / TARGET_UPDATE_MS, "1/s", "min"),
        "td3_speedup_vs_torchrl": Metric(ref_wall / fast_wall, MIN_SPEEDUP, "x", "min"),
        "td3_speedup_vs_torchrl_cpu": Metric(ref_cpu / fast_cpu, MIN_SPEEDUP, "x", "min"),
    }
    # late in a run: after `age` updates Adam's moments of dead ReLU units are subnormal
    # (rmpl.loss, "Subnormal floats"); the same state timed without, then with, flush-to-zero
    # (in that order: flushing rewrites the subnormals as zeros)
    aged = variants["fast"]
    aged.flush_denormal = False  # without flush-to-zero: let them accumulate
    for _ in range(1000 if quick else 3000):
        aged.train_step(replay)
    out["critic_adam_subnormal_frac"] = Metric(subnormal_fraction(aged), None, "", "max")
    sub, ftz = time_with_and_without_flush(aged, replay, blocks)
    out["td3_update_aged_ms"] = Metric(ftz[0], TARGET_UPDATE_MS, "ms", "max")
    out["td3_update_aged_cpu_ms"] = Metric(ftz[1], TARGET_UPDATE_MS, "ms", "max")
    out["td3_update_aged_subnormal_cpu_ms"] = Metric(sub[1], None, "ms", "max")
    run_update_ms = ftz[1]  # what an update costs in a run, for the projections below
    after_env = update_after_env_ms(aged, replay, 60 if quick else 300)
    if after_env is not None:  # ... and, in an image run, after an env step: the one to project
        out["td3_update_after_env_cpu_ms"] = Metric(after_env, TARGET_UPDATE_MS, "ms", "max")
    if saved is not None:  # the same, in a real run's saved networks and Adam state
        n_obs = saved._actor_layers[0][0].shape[1]
        saved_replay = _filled_replay(5_000, n_obs, saved._loc.numel(), capacity=300_000)
        out["ckpt_critic_adam_subnormal_frac"] = Metric(subnormal_fraction(saved), None, "", "max")
        sub_c, ftz_c = time_with_and_without_flush(saved, saved_replay, blocks)
        out["ckpt_td3_update_cpu_ms"] = Metric(ftz_c[1], TARGET_UPDATE_MS, "ms", "max")
        out["ckpt_td3_update_subnormal_cpu_ms"] = Metric(sub_c[1], None, "ms", "max")
    # where the fp32 time goes: the products alone, at the measured rate of the largest one
    rate = gemm_gflops(reps=50 if quick else 200)
    floor = update_flops(variants["fast"]) / rate / 1e6
    out["critic_gemm_gflops"] = Metric(rate, None, "GFLOP/s", "min")
    out["td3_update_gemm_floor_ms"] = Metric(floor, None, "ms", "max")
    out["td3_update_non_gemm_ms"] = Metric(fast_cpu - floor, None, "ms", "max")
    n_steps = 50 if quick else 300
    env = env_step_ms(n_steps, pixels=False)
    if env is not None:
        out["env_step_ms"] = Metric(env[0], None, "ms", "max")
        out["env_step_cpu_ms"] = Metric(env[1], None, "ms", "max")
    stack = stack_step_ms(n_steps)
    if stack is not None:
        out["stack_step_ms"] = Metric(stack[0], None, "ms", "max")
        out["stack_step_cpu_ms"] = Metric(stack[1], None, "ms", "max")
        out["policy_step_cpu_ms"] = Metric(stack[2], None, "ms", "max")
    # CPU times: what a run costs on a core of its own, whatever else ran meanwhile
    if stack is not None:
        step_ms = stack[1] + stack[2]
    elif env is not None:
        step_ms = env[1]
    else:
        return out
    sweep = projected_sweep_minutes(step_ms, run_update_ms, steps_per_run=steps_per_run)
    out["projected_sweep_A_state_min"] = Metric(sweep, None, "min", "max")
    # Experiment A as the issue states it: image observations, and the recipe's teacher
    # labelling every step (trainer.label_online); evaluations come on top (module docstring)
    pix = stack_step_ms(n_steps, pixels=True)
    lab = label_ms(30 if quick else 100)
    if pix is not None:
        out["stack_step_pixels_cpu_ms"] = Metric(pix[1], None, "ms", "max")
        img_ms = pix[1] + pix[2] + (lab or 0.0)
        if lab is not None:
            out["teacher_label_cpu_ms"] = Metric(lab, None, "ms", "max")
        upd = after_env if after_env is not None else run_update_ms
        sweep = projected_sweep_minutes(img_ms, upd, steps_per_run=steps_per_run)
        out["projected_sweep_A_rl_min"] = Metric(sweep, None, "min", "max")
        # the whole recipe of each run, as conf/ sets it: demonstrations, DAgger, BC, the critic
        # warm-up, RL and the periodic evaluations (evaluation episodes at the full horizon)
        critic = critic_update_ms(aged, replay, 30 if quick else 150)
        bc = bc_update_ms(obs_dim, n=30 if quick else 150)
        out["td3_critic_update_cpu_ms"] = Metric(critic, None, "ms", "max")
        out["bc_update_cpu_ms"] = Metric(bc, None, "ms", "max")
        step = pix[1] + pix[2]
        runs = {
            name: projected_run_minutes(
                recipe_budget(name),
                step_ms=step,
                label_ms_=lab or 0.0,
                update_ms=upd,
                critic_ms=critic,
                bc_ms=bc,
            )  # fmt: skip
            for name in ("rpl_single", "vl_single")
        }
        for name, minutes in runs.items():
            out[f"projected_run_{name}_cpu_min"] = Metric(minutes, None, "min", "max")
        # 5 seeds of each on 2 cores, jobs packed perfectly, the VAE already cached
        sweep_full = 5 * sum(runs.values()) / 2
        out["projected_sweep_A_min"] = Metric(sweep_full, 90.0, "min", "max")
    return out
