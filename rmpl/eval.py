"""``python -m rmpl.eval experiment=NAME [policy=learned|zero|random|heuristic] ...``.

What is evaluated (``policy=learned``): ``checkpoint=PATH``, else ``run=DIR``, else every
finished seed of the training experiment that the eval experiment names (``eval_of``, default
its own ``name``), newest sweep first. Each is run for ``eval.trials`` trials (default 50, the
paper's) on the fixed scene seeds ``eval.seed + i`` (training never uses seeds >= 10^6) with the
deterministic actor. ``policy=zero`` is the RMPflow baseline with no residual, ``policy=random``
a uniformly random residual, ``policy=heuristic`` the hand-written residual of
:mod:`rmpl.heuristic`: the floors beside every learned number. ``policy=oracle`` is classical
RMPflow with the analytic collision-avoidance leaf (:mod:`rmpl.rmp.collision`, true obstacle
geometry) and a zero residual.

Writes ``eval.json`` (``trials``, ``success_rate``, ``success_ci95`` (Wilson 95%, per
checkpoint; ``None`` when checkpoints are pooled), ``near_goal_rate``, ``failure_rate``,
``collision_rate``, ..., ``per_trial``, ``per_checkpoint``, ``across_seeds`` mean/std,
``by_count`` with ``eval.obstacle_counts``) into its own output directory and a copy beside each
checkpoint, and prints a table. The output directory is named from the overrides and the run or
checkpoint evaluated (``outputs/eval/NAME/eval.trials=50,run=sweeps+study+x_s0``), so that
evaluations of different runs never share one. The copy is ``eval_NAME.json`` when the evaluation
ran with the experiment's own settings, and ``eval_NAME,KEY=VALUE,....json`` listing every
setting (``policy``, ``eval``, ``env``, ``rmp``, ``obs``) that differed otherwise
(:func:`settings_tag`; ``eval_NAME,settings=DIGEST.json`` when that list is too long for a file
name; ``eval.json`` holds it as ``settings``): a diagnostic evaluation (``eval.obstacle_noise=0.05``, ``debug=smoke``)
never overwrites the canonical one. A checkpoint other than the run's final ``checkpoint.pt``
(``checkpoint=RUN/best.pt``) gets ``...,checkpoint=best.json``: the canonical copy is always the
final checkpoint's.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModuleBase

from rmpl.config import CONF_DIR, flatten, hydra_app, to_container
from rmpl.errors import UsageError
from rmpl.outcomes import RATES

POLICIES = ("learned", "zero", "random", "heuristic", "oracle")
# env settings that change the rendered image: an image policy is evaluated with its training
# run's values (its VAE was trained on those images), whatever the evaluation's config says
RENDER_KEYS = ("image_size", "shadows")
# eval.readout: what a policy trained with obs.readout=true reads (rmpl.perception.readout)
READOUTS = (
    "latent",
    "truth",
    "first",
    "truth_repeat",
    "truth_ordered",
    "padded",
    "padded_first",
    "set_cnn",
)


class ConstantResidual(TensorDictModuleBase):
    """``policy=zero`` (baseline only) or ``policy=random`` (uniform residual, seeded)."""

    def __init__(self, kind: str, seed: int = 0):
        super().__init__()
        self.in_keys, self.out_keys = ["observation"], ["action"]
        self.kind = kind
        self.gen = torch.Generator().manual_seed(seed)

    def forward(self, td):
        shape = (*td.batch_size, 7)
        if self.kind == "zero":
            td["action"] = torch.zeros(shape)
        else:
            td["action"] = torch.rand(shape, generator=self.gen) * 2 - 1
        return td


def find_checkpoints(cfg: DictConfig) -> list[Path]:
    """Checkpoints named by ``checkpoint=`` / ``run=``, else finished runs of the experiment."""
    if cfg.checkpoint:
        p = Path(cfg.checkpoint)
        if not p.is_file():
            raise UsageError(f"checkpoint={p} does not exist")
        return [p]
    if cfg.run:
        d = Path(cfg.run)
        for name in ("checkpoint.pt", "best.pt"):
            if (d / name).is_file():
                return [d / name]
        raise UsageError(f"run={d} holds no checkpoint.pt")
    exp = cfg.eval_of or cfg.name
    found = []
    for root in (Path("sweeps") / exp, Path("outputs") / "train" / exp):
        if root.is_dir():
            found += [f.parent for f in root.rglob("finished")]
    if not found:
        raise UsageError(
            f"no finished run of experiment {exp!r} under sweeps/{exp} or outputs/train/{exp}; "
            f"make one with: python -m rmpl.train experiment={exp} seed=0..4"
        )
    found.sort(key=lambda d: (d / "finished").stat().st_mtime, reverse=True)
    return [d / "checkpoint.pt" for d in found]


def grid_cell(checkpoint: Path) -> str:
    """The sweep cell a run belongs to: its run directory's overrides without ``seed=``.

    Sweep jobs live in ``sweeps/<experiment>/<override_dirname>`` (e.g.
    ``rmp.action_scale=2,seed=3``), so runs that differ only in their seed share a cell
    (``rmp.action_scale=2``); ``default`` when nothing but the seed was overridden."""
    name = checkpoint.parent.name
    items = [i for i in name.split(",") if i and not i.startswith("seed=")]
    return ",".join(items) or "default"


def padded_readout(state: dict, vae, readout, setting: str = "eval.readout=padded"):
    """``eval.readout=padded`` (and ``padded_first``, held): the readout of the run's VAE with
    the same slots, refitted on the VAE's collection with 1 to n obstacles, each empty slot
    labelled by an ordered copy of a present obstacle (:func:`rmpl.perception.readout.fit_readout`;
    fitted once, cached beside the VAE as ``readout_n1..n_sn_ordered.pt``); None for a run
    without a readout. ``setting`` names the setting in an error about the VAE's collection."""
    if readout is None:
        return None
    from rmpl.perception.readout import resolve_readout

    n = readout.num_slots
    counts = tuple(range(1, n + 1))
    ro, _ = resolve_readout(state["vae"]["path"], vae, counts, n, "ordered", setting)
    return ro


def load_learned(path: Path, device: str = "cpu"):
    """(checkpoint, training config dict, vae, readout) from a training checkpoint; ``readout``
    (:mod:`rmpl.perception.readout`) is None unless the run trained with ``obs.readout=true``."""
    from rmpl.train import load_checkpoint

    s = load_checkpoint(path)
    if "updater" not in s or "config" not in s:
        raise UsageError(f"checkpoint={path} is not an rmpl.train checkpoint")
    tcfg = s["config"]
    vae = None
    if tcfg["obs"]["kind"] == "vision":
        from rmpl.vision.vae import load_vae

        vae, _ = load_vae(s["vae"]["path"])
    readout = None
    if tcfg["obs"].get("readout", False):
        from rmpl.perception.readout import LatentReadout

        try:
            readout = LatentReadout.load(Path(s["vae"]["readout"]["path"]))
        except ValueError as e:
            raise UsageError(f"checkpoint={path}: {e}") from None
    return s, tcfg, vae, readout


def build_actor(state: dict, env, tcfg: dict):
    from rmpl.agent import make_actor

    actor = make_actor(
        env.observation_spec["observation"],
        env.action_spec,
        hidden=tuple(tcfg["algo"]["actor_hidden"]),
    )
    if "actor" not in state:
        raise UsageError("checkpoint has no actor weights")
    actor.load_state_dict(state["actor"])
    return actor.eval()


def evaluate_policy(
    env,
    policy,
    *,
    trials: int,
    seed: int,
    record_dir: Path | None = None,
    record_all: bool = False,
    video: bool = False,
    vae=None,
    tag: str = "",
) -> list[dict]:
    """``trials`` episodes on scenes ``seed + i``. With ``record_dir``: every trial is recorded to
    Rerun when ``record_all``, else only the first failure (always kept, for debugging)."""
    from rmpl.rollout import run_episode

    out, kept_failure = [], False
    for i in range(trials):
        rec = vid = None
        stem = f"{tag}scene{seed + i}"
        if record_dir is not None:
            from rmpl.viz import EpisodeRecorder

            rec = EpisodeRecorder(
                record_dir / f"{stem}.rrd", env, vae=vae, meta={"scene_seed": seed + i}
            )
        if video and record_dir is not None:
            from rmpl.video import EpisodeVideo

            vid = EpisodeVideo(env, path=record_dir / f"{stem}.mp4")

        def on_step(td, rec=rec, vid=vid):
            if rec is not None:
                rec.step(td)
            if vid is not None:
                vid.step(td)

        r = run_episode(env, policy, seed + i, on_step=on_step)
        r["scene_seed"] = seed + i
        if rec is not None:
            keep = record_all or (r["outcome"] == "failure" and not kept_failure)
            path = rec.finish(r)
            if keep:
                kept_failure |= r["outcome"] == "failure"
                r["recording"] = str(path)
            else:
                from rmpl.viz import sidecar_path

                path.unlink(missing_ok=True)
                sidecar_path(path).unlink(missing_ok=True)
        if vid is not None:
            r["video"] = str(vid.finish(r))
        out.append(r)
    return out


def aggregate(groups: list[dict]) -> dict:
    """Top-level rates over all trials, and mean/std of each rate across checkpoints (seeds)."""
    from rmpl.rollout import summarize

    allt = [t for g in groups for t in g["per_trial"]]
    top = summarize(allt)
    top.update(_no_pooled_ci(groups))
    # across checkpoints (seeds): each one's trials pooled over its obstacle counts
    by_ckpt: dict = {}
    for g in groups:
        by_ckpt.setdefault(g["checkpoint"], []).extend(g["per_trial"])
    per = [summarize(t) for t in by_ckpt.values()]
    top["across_seeds"] = {
        k: {"mean": float(np.mean([p[k] for p in per])), "std": float(np.std([p[k] for p in per]))}
        for k in RATES
    }
    return top


def _no_pooled_ci(groups: list[dict]) -> dict:
    """No Wilson interval for trials pooled over several checkpoints or obstacle counts: the
    checkpoints share their scenes and fail alike, so the pooled trials are not independent."""
    return {"success_ci95": None} if len(groups) > 1 else {}


def table(rows: list[tuple[str, dict]]) -> str:
    head = f"{'what':<34} {'trials':>6} {'success':>8} {'95% CI':>9} {'near':>6} {'fail':>6} {'collide':>8} {'dist':>6} {'path':>6} {'clear':>7} {'jl_margin':>9}"
    lines = [head, "-" * len(head)]
    for name, s in rows:
        clear = s.get("min_clearance")
        ci = s.get("success_ci95")
        ci = f"{ci[0] * 100:.0f}-{ci[1] * 100:.0f}%" if ci else "-"
        lines.append(
            f"{name[:34]:<34} {s['trials']:>6} {s['success_rate']:>8.0%} {ci:>9} {s['near_goal_rate']:>6.0%} "
            f"{s['failure_rate']:>6.0%} {s['collision_rate']:>8.0%} {s['mean_final_dist']:>6.3f} "
            f"{s['mean_path_length']:>6.2f} {(clear if clear is not None else float('nan')):>7.3f} "
            f"{s['joint_limit_margin']:>9.3f}"
        )
    return "\n".join(lines)


SETTINGS = ("policy", "eval", "env", "rmp", "obs")  # what an evaluation's numbers depend on


def _experiment_defaults(name: str) -> DictConfig:
    """The composed config of ``experiment=name`` without any other override."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    overrides = (
        [f"experiment={name}"] if (CONF_DIR / "experiment" / f"{name}.yaml").exists() else []
    )
    if GlobalHydra.instance().is_initialized():  # inside the Hydra app
        return compose("config", overrides=overrides)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=overrides)


def _item(v) -> str:
    """A value as it reads in a file name (``/`` as ``+``)."""
    text = v if isinstance(v, str) else json.dumps(v, separators=(",", ":"))
    return text.replace("/", "+")


def settings_tag(cfg: DictConfig) -> str:
    """The evaluation settings of ``cfg`` that differ from its experiment's own, as sorted
    ``key=value`` items joined by ``,`` ('' when there are none)."""
    ref = _experiment_defaults(str(cfg.name))
    a = flatten({k: to_container(cfg[k]) if isinstance(cfg[k], DictConfig) else cfg[k]
                  for k in SETTINGS if k in cfg})  # fmt: skip
    b = flatten({k: to_container(ref[k]) if isinstance(ref[k], DictConfig) else ref[k]
                  for k in SETTINGS if k in ref})  # fmt: skip
    diff = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
    if a.get("eval.readout") != "set_cnn":  # the perception's settings mean nothing without it
        diff = [k for k in diff if not k.startswith("eval.perception.")]
    return ",".join(f"{k}={_item(a.get(k))}" for k in diff)


def render_settings(env_cfg: dict, train_env: dict) -> tuple[dict, list[str]]:
    """``env_cfg`` with the training run's :data:`RENDER_KEYS`, and a note per changed key.

    A run trained before a key existed used its default (``TaskConfig``'s), not the
    evaluation's value."""
    from dataclasses import fields

    from rmpl.env.task import TaskConfig

    defaults = {f.name: f.default for f in fields(TaskConfig)}
    out, notes = dict(env_cfg), []
    for k in RENDER_KEYS:
        v = train_env.get(k, defaults[k])
        if out.get(k) != v:
            notes.append(f"env.{k}={_item(v)} (the training run's, not {_item(out.get(k))})")
            out[k] = v
    return out, notes


def run_eval(cfg: DictConfig, out_dir: Path) -> dict:
    from rmpl.heuristic import HeuristicResidual
    from rmpl.rollout import summarize
    from rmpl.settings import task_config
    from rmpl.stack import make_stack

    if cfg.policy not in POLICIES:
        raise UsageError(f"policy={cfg.policy}; allowed: {', '.join(POLICIES)}")
    trials, seed = int(cfg.eval.trials), int(cfg.eval.seed)
    if trials <= 0:
        raise UsageError(f"eval.trials={trials} must be a positive integer")
    noise = float(cfg.eval.get("obstacle_noise", 0.0))  # m; rmpl.obs.ObstacleNoise (a diagnostic)
    if noise < 0:
        raise UsageError(f"eval.obstacle_noise={noise} must be >= 0 (metres)")
    readout_src = str(cfg.eval.get("readout", "latent"))  # a diagnostic (rmpl.perception.readout)
    if readout_src not in READOUTS:
        raise UsageError(f"eval.readout={readout_src!r}; allowed: {', '.join(READOUTS)}")
    leaf = str(cfg.eval.get("collision_leaf", "none"))  # rmpl.rmp.collision on what obstacles
    if leaf not in ("none", "truth", "readout"):
        raise UsageError(f"eval.collision_leaf={leaf!r}; allowed: none, truth, readout")
    # a floor on the image: the classical tree avoiding what a readout policy's run reads off z
    borrowed = leaf == "readout" and cfg.policy in ("zero", "oracle")
    if leaf == "readout" and cfg.policy not in ("learned", "zero", "oracle"):
        raise UsageError("eval.collision_leaf=readout needs policy=learned, zero or oracle")
    if borrowed and not (cfg.run or cfg.checkpoint):
        raise UsageError(
            f"policy={cfg.policy} eval.collision_leaf=readout reads the VAE and readout of a "
            "run=DIR or checkpoint=PATH trained with obs.readout=true; give one"
        )
    radius = float(cfg.eval.get("perceived_radius", 0.06))
    if leaf == "readout" and not radius > 0:
        raise UsageError(f"eval.perceived_radius={radius} must be > 0 (metres)")
    # a deployment margin: the clearance features' spheres at the readout's positions (None: the
    # training run's obs.clearance_radius)
    clr = cfg.eval.get("clearance_radius")
    if clr is not None and (isinstance(clr, bool) or not isinstance(clr, (int, float)) or clr <= 0):
        raise UsageError(f"eval.clearance_radius={clr} must be > 0 (metres) or null")
    # a deployment margin along the camera's ray for the perceived spheres (PerceivedObstacles)
    margin = cfg.eval.get("depth_margin", 0.0)
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not margin >= 0:
        raise UsageError(f"eval.depth_margin={margin} must be >= 0 (metres)")
    margin = float(margin)
    from rmpl.perception.readout import DEPTH_SIDES

    side = cfg.eval.get("depth_side", "both")
    if side not in DEPTH_SIDES:
        raise UsageError(f"eval.depth_side={side!r}; allowed: {', '.join(DEPTH_SIDES)}")
    if side != "both" and not margin:
        raise UsageError(f"eval.depth_side={side} needs eval.depth_margin > 0 (metres)")
    torch.set_num_threads(int(cfg.threads))
    counts = list(cfg.eval.obstacle_counts) if cfg.eval.obstacle_counts else [None]
    env_cfg = to_container(cfg.env)
    groups, render_notes = [], []
    if cfg.policy == "learned" or borrowed:
        sources = [(p, *load_learned(p)) for p in find_checkpoints(cfg)]
    else:
        sources = [(None, None, OmegaConf.to_container(cfg, resolve=True), None, None)]
    cells = sorted({grid_cell(p) for p, *_ in sources if p is not None})
    multi_cell = len(cells) > 1
    if readout_src != "latent" and not any(s[4] is not None for s in sources):
        raise UsageError(
            f"eval.readout={readout_src} needs a policy trained with obs.readout=true (none of "
            "the checkpoints to evaluate was)"
        )
    if leaf == "readout" and not all(s[4] is not None for s in sources):
        raise UsageError(
            "eval.collision_leaf=readout needs policies trained with obs.readout=true (it avoids "
            "the obstacles their readout sees)"
        )
    clearance_runs = [s[4] is not None and s[2]["obs"].get("obstacle_features") == "clearance"
                      for s in sources]  # fmt: skip
    if clr is not None and (cfg.policy != "learned" or not all(clearance_runs)):
        raise UsageError(
            "eval.clearance_radius needs policy=learned trained with obs.readout=true and "
            "obs.obstacle_features=clearance (it sizes the spheres at the readout's positions)"
        )
    if margin and leaf != "readout" and not (cfg.policy == "learned" and all(clearance_runs)):
        raise UsageError(
            "eval.depth_margin needs spheres at perceived positions: eval.collision_leaf=readout, "
            "or policy=learned trained with obs.readout=true and obs.obstacle_features=clearance"
        )
    if readout_src in ("padded", "padded_first"):  # z's readout refitted on 1..n obstacles
        setting = f"eval.readout={readout_src}"
        sources = [
            (p, st, tc, v, padded_readout(st, v, ro, setting)) for p, st, tc, v, ro in sources
        ]
    perceptions = []
    if readout_src == "set_cnn":  # a CNN on the first image in the readout's place
        from rmpl.perception.set_cnn import perception_for_run
        from rmpl.settings import CnnSettings

        perception = CnnSettings(**to_container(cfg.eval.perception))
        for i, (p, st, tc, v, ro) in enumerate(sources):
            if ro is not None:
                net, where = perception_for_run(task_config(tc["env"], pixels=True), tc["rmp"],
                                                ro.num_slots, perception,
                                                progress=bool(cfg.trainer.progress), vae=v,
                                                vae_path=st.get("vae", {}).get("path"))  # fmt: skip
                print(f"[rmpl.eval] {p}: eval.readout=set_cnn reads {where}")
                perceptions.append(str(where))
                sources[i] = (p, st, tc, v, net)
    for path, state, tcfg, vae, readout in sources:
        obs_kind = tcfg["obs"]["kind"] if cfg.policy == "learned" or borrowed else "state"
        run_env = env_cfg
        if obs_kind == "vision":
            run_env, notes = render_settings(env_cfg, tcfg["env"])
            for note in notes:
                print(f"[rmpl.eval] {path}: {note}")
            render_notes += [f"{path}: {n}" for n in notes]
        task = task_config(run_env, pixels=obs_kind == "vision")
        for n in counts:
            t = task if n is None else replace(task, num_obstacles=int(n), min_obstacles=None)
            with_leaf = cfg.policy == "oracle" or leaf != "none"
            rmp = dict(tcfg["rmp"], collision=True) if with_leaf else tcfg["rmp"]
            env = make_stack(
                t,
                rmp=rmp,
                obs_kind=obs_kind,
                relative=tcfg["obs"]["relative"],
                # runs trained before the setting existed: the evaluation's own value
                obstacle_padding=tcfg["obs"].get(
                    "obstacle_padding", cfg.obs.get("obstacle_padding", "zeros")
                ),
                # part of the actor's input: always the training run's (off before it existed)
                obstacle_velocity=bool(tcfg["obs"].get("obstacle_velocity", False)),
                obstacle_features=tcfg["obs"].get("obstacle_features", "full"),
                clearance_radius=float(
                    clr if clr is not None else tcfg["obs"].get("clearance_radius", 0.06)
                ),
                actor_latent=bool(tcfg["obs"].get("actor_latent", True)),
                obstacle_noise=noise,
                vae=vae,
                readout=readout,
                readout_truth=readout_src.startswith("truth"),
                perceived_radius=radius if leaf == "readout" else None,
                depth_margin=margin,
                depth_side=side,
                # first, padded_first: hold the positions read at the first step;
                # truth_repeat|ordered: empty slots read copies of present obstacles, not zeros
                readout_hold=readout_src in ("first", "padded_first", "set_cnn"),
                readout_padding=readout_src.removeprefix("truth_")
                if readout_src.startswith("truth_")
                else "zeros",
                seed=seed,
            )
            if cfg.policy == "learned":
                policy = build_actor(state, env, tcfg)
            elif cfg.policy == "heuristic":
                policy = HeuristicResidual(action_scale=tcfg["rmp"]["action_scale"])
            else:  # zero, random; oracle = zero residual on the tree with the collision leaf
                policy = ConstantResidual("zero" if cfg.policy == "oracle" else cfg.policy, seed)
            tag = (f"seed{tcfg['seed']}_" if path else "") + (f"n{n}_" if n is not None else "")
            per_trial = evaluate_policy(
                env, policy, trials=trials, seed=seed, record_dir=out_dir / "recordings",
                record_all=bool(cfg.record), video=bool(cfg.eval.video), vae=vae, tag=tag,
            )  # fmt: skip
            env.close()
            cell = grid_cell(path) if path else None
            label = (
                f"{cfg.policy}"
                + (f" [{cell}]" if cell and multi_cell else "")
                + (f" seed={tcfg['seed']}" if path else "")
                + (f" n={n}" if n is not None else "")
            )
            groups.append({"checkpoint": str(path) if path else None, "train_seed": tcfg.get("seed"), "num_obstacles": t.num_obstacles,
                           "cell": cell, "label": label, "summary": summarize(per_trial), "per_trial": per_trial})  # fmt: skip
    result = {"experiment": cfg.name, "policy": cfg.policy, "eval_seed": seed, **aggregate(groups)}
    if noise:
        result["obstacle_noise"] = noise
    if readout_src != "latent":
        result["readout"] = readout_src
    if perceptions:
        result["set_perception"] = sorted(set(perceptions))
    if clr is not None:
        result["clearance_radius"] = float(clr)
    if margin:
        result["depth_margin"] = margin
        result["depth_side"] = side
    if leaf != "none":
        result["collision_leaf"] = leaf
        if leaf == "readout":
            result["perceived_radius"] = radius
    if render_notes:  # render settings taken from the training runs (render_settings)
        result["render_from_run"] = render_notes
    if counts != [None]:
        result["by_count"] = {
            str(n): {**summarize([t for g in groups if g["num_obstacles"] == n for t in g["per_trial"]]),
                     **_no_pooled_ci([g for g in groups if g["num_obstacles"] == n]),
                     "across_seeds": aggregate([g for g in groups if g["num_obstacles"] == n])["across_seeds"]}
            for n in counts
        }  # fmt: skip
    if cells:  # one entry per sweep cell: runs that differ only in their training seed
        result["by_cell"] = {
            c: {**summarize([t for g in groups if g["cell"] == c for t in g["per_trial"]]),
                **_no_pooled_ci([g for g in groups if g["cell"] == c]),
                "runs": len({g["checkpoint"] for g in groups if g["cell"] == c}),
                "across_seeds": aggregate([g for g in groups if g["cell"] == c])["across_seeds"]}
            for c in cells
        }  # fmt: skip
    result["per_checkpoint"] = [
        {k: g[k] for k in ("checkpoint", "train_seed", "num_obstacles", "cell", "label", "summary")}
        for g in groups
    ]
    result["per_trial"] = [{**t, "group": g["label"]} for g in groups for t in g["per_trial"]]
    tag = settings_tag(cfg)
    result["settings"] = tag  # what differed from the experiment's own evaluation ('' if nothing)
    out_dir.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, indent=2, default=float)
    (out_dir / "eval.json").write_text(text)
    copy_name = f"eval_{cfg.name}{',' + tag if tag else ''}.json"
    if len(copy_name) > 200:  # file names stop at 255 bytes: a digest of the tag instead
        digest = hashlib.sha1(tag.encode()).hexdigest()[:12]
        copy_name = f"eval_{cfg.name},settings={digest}.json"
    for g in groups:
        if g["checkpoint"]:  # from memory: another evaluation may be writing out_dir meanwhile
            ckpt = Path(g["checkpoint"])
            # the final checkpoint's copy is eval_NAME...json; another file's (best.pt) says so
            dst = ckpt.parent / (
                copy_name
                if ckpt.name == "checkpoint.pt"
                else f"{copy_name[: -len('.json')]},checkpoint={ckpt.stem}.json"
            )
            tmp = dst.with_name(dst.name + ".tmp")
            tmp.write_text(text)
            tmp.replace(dst)
    rows = [(g["label"], g["summary"]) for g in groups] + [("ALL", result)]
    print(table(rows))
    acr = result["across_seeds"]
    print(
        "across seeds: "
        + ", ".join(f"{k} {v['mean']:.0%} ± {v['std']:.0%}" for k, v in acr.items())
    )
    if multi_cell:
        print(f"{len(cells)} sweep cells (runs that differ in more than the seed); ALL pools them:")
        for c, v in result["by_cell"].items():
            acs = v["across_seeds"]["success_rate"]
            print(f"  [{c}] {v['runs']} run(s): success {acs['mean']:.0%} ± {acs['std']:.0%}")
    print(f"[rmpl.eval] wrote {out_dir / 'eval.json'}")
    return result


main = hydra_app(run_eval, "eval")

if __name__ == "__main__":
    main()
