"""``python -m rmpl.eval experiment=NAME [policy=learned|zero|random|heuristic] ...``.

What is evaluated (``policy=learned``): ``checkpoint=PATH``, else ``run=DIR``, else every
finished seed of the training experiment that the eval experiment names (``eval_of``, default
its own ``name``), newest sweep first. Each is run for ``eval.trials`` trials (default 50, the
paper's) on fixed scenes with the deterministic actor: ``eval.scenes`` (``validation``, seeds
5e6 + i; ``test``, 9e6 + i, docs/protocol.md) unless ``eval.seed`` names the first.
``policy=zero`` is the RMPflow baseline with no residual, ``policy=random`` a uniformly random
residual, ``policy=heuristic`` the hand-written residual of :mod:`rmpl.heuristic`: the floors
beside every learned number. ``policy=oracle`` is classical RMPflow with the analytic
collision-avoidance leaf (:mod:`rmpl.rmp.collision`, true obstacle geometry) and a zero residual.

The policy is the run's (its ``obs`` and ``rmp`` come from its stored config, whatever the
evaluation's config says), and so is its perception: a policy with a readout
(``obs.readout=true``) is deployed as its stored ``obs.deploy`` says
(:class:`rmpl.settings.DeploySettings`: the readout of z, the padded readout or the obstacle-set
CNN; held or not -- every image is read when the obstacles move; a depth margin), so a run's
canonical evaluation needs no flag. A run stored before ``obs.deploy`` existed is deployed on the
readout of every image with no margin, as it was evaluated then; one trained with a setting this
version no longer has is refused with one line.

Diagnostics that hand the policy privileged information: ``eval.privileged=positions`` (it reads
the simulator's positions instead of its perception's) and ``eval.privileged=leaf`` (the analytic
collision leaf on the true obstacles joins its tree); ``eval.collision_leaf=perceived`` adds the
leaf on spheres at the run's perceived positions instead (a hybrid; with ``policy=zero`` or
``oracle`` and ``run=DIR``: the classical floor on that run's perception).

Writes ``eval.json`` (``trials``, ``success_rate``, ``success_ci95`` (Wilson 95%, per
checkpoint; ``None`` when checkpoints are pooled), ``near_goal_rate``, ``failure_rate``,
``collision_rate``, ..., ``per_trial``, ``per_checkpoint``, ``across_seeds`` mean/std,
``by_count`` with ``eval.obstacle_counts``) into its own output directory and a copy beside each
checkpoint, and prints a table. The output directory is named from the overrides and the run or
checkpoint evaluated (``outputs/eval/NAME/eval.trials=50,run=sweeps+study+x_s0``), so that
evaluations of different runs never share one. The copy is ``eval_NAME.json`` when the evaluation
ran with the experiment's own settings, and ``eval_NAME,KEY=VALUE,....json`` listing every
setting (``policy``, ``eval``, ``env``, ``rmp``) that differed otherwise
(:func:`settings_tag`; ``eval_NAME,settings=DIGEST.json`` when that list is too long for a file
name; ``eval.json`` holds it as ``settings``): a diagnostic evaluation (``eval.privileged=...``,
``debug=smoke``) never overwrites the canonical one; a privileged one is always tagged, even when
its experiment sets it. A checkpoint other than the run's final ``checkpoint.pt``
(``checkpoint=RUN/best.pt``) gets ``...,checkpoint=best.json``: the canonical copy is always the
final checkpoint's.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig
from tensordict.nn import TensorDictModuleBase

from rmpl.archive import archive_eval, archive_pretrained, archive_run
from rmpl.checkpoint import load_checkpoint
from rmpl.config import CONF_DIR, flatten, hydra_app, to_container
from rmpl.errors import UsageError
from rmpl.outcomes import RATES
from rmpl.settings import (
    EvalSettings,
    ObsSettings,
    Reading,
    RmpSettings,
    RunSettings,
    task_config,
)

# env settings that change the rendered image: an image policy is evaluated with its training
# run's values (its VAE was trained on those images), whatever the evaluation's config says
RENDER_KEYS = ("image_size", "shadows")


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
    # a finished run whose checkpoint was deleted (to save space) holds results only
    kept = [d for d in found if (d / "checkpoint.pt").is_file()]
    if not kept:
        held = f"; {len(found)} hold results only, no checkpoint.pt" if found else ""
        raise UsageError(
            f"no finished run of experiment {exp!r} with a checkpoint under sweeps/{exp} or "
            f"outputs/train/{exp}{held}; make one with: python -m rmpl.train experiment={exp} "
            "seed=0..4"
        )
    found = kept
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


def padded_readout(state: dict, vae, readout, setting: str = "obs.deploy.source=padded"):
    """``obs.deploy.source=padded``: the readout of the run's VAE with the same slots, refitted on
    the VAE's collection with 1 to n obstacles, each empty slot labelled by an ordered copy of a
    present obstacle (:func:`rmpl.perception.readout.fit_readout`; fitted once, cached beside the
    VAE as ``readout_n1..n_sn_ordered.pt``). ``setting`` names the setting in an error about
    the VAE's collection."""
    from rmpl.perception.readout import resolve_readout

    n = readout.num_slots
    counts = tuple(range(1, n + 1))
    ro, _ = resolve_readout(state["vae"]["path"], vae, counts, n, "ordered", setting)
    return ro


def run_settings(tcfg: dict, where: str) -> tuple[ObsSettings, RmpSettings]:
    """(obs, rmp) settings of a run's stored config; ``where`` (``checkpoint=PATH``) prefixes an
    error (a setting this version no longer has, or an impossible one)."""
    try:
        return ObsSettings.from_dict(tcfg["obs"]), RmpSettings.from_dict(tcfg["rmp"])
    except UsageError as e:
        raise UsageError(f"{where}: {e}") from None


def load_learned(path: Path, device: str = "cpu"):
    """(checkpoint, training config dict, vae, readout) from a training checkpoint; ``readout``
    (:mod:`rmpl.perception.readout`) is None unless the run trained with ``obs.readout=true``."""
    s = load_checkpoint(path)
    if "updater" not in s or "config" not in s:
        raise UsageError(f"checkpoint={path} is not an rmpl.train checkpoint")
    tcfg = s["config"]
    obs, _ = run_settings(tcfg, f"checkpoint={path}")
    vae = None
    if obs.kind == "vision":
        from rmpl.vision.vae import CheckpointError, load_vae

        try:
            vae, _ = load_vae(s["vae"]["path"])
        except (OSError, CheckpointError) as e:
            raise UsageError(
                f"checkpoint={path}: its VAE {s['vae']['path']} cannot be read ({e})"
            ) from None
    readout = None
    if obs.readout:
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


# what an evaluation's numbers depend on (a learned policy's obs and rmp are its run's, whatever
# the evaluation's config says; rmp still sets the floors' tree)
SETTINGS = ("policy", "eval", "env", "rmp")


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


def _flat_settings(cfg: DictConfig) -> dict:
    flat = flatten({k: to_container(cfg[k]) if isinstance(cfg[k], DictConfig) else cfg[k]
                    for k in SETTINGS if k in cfg})  # fmt: skip
    flat.pop("eval.archive", None)  # where the result is kept, not what it measured
    return flat


def settings_tag(cfg: DictConfig) -> str:
    """The evaluation settings of ``cfg`` that differ from its experiment's own, as sorted
    ``key=value`` items joined by ``,`` ('' when there are none); a privileged diagnostic
    (``eval.privileged``) is always among them, even when its experiment sets it."""
    a, b = _flat_settings(cfg), _flat_settings(_experiment_defaults(str(cfg.name)))
    diff = {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)}
    if a.get("eval.privileged", "none") != "none":
        diff.add("eval.privileged")
    return ",".join(f"{k}={_item(a.get(k))}" for k in sorted(diff))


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


@dataclass
class Source:
    """What one evaluated policy is built from: its checkpoint (None for a floor without a run),
    the run's stored config and typed settings, its VAE and its perception (what its readout
    slots read when deployed: a LatentReadout or a SetPerception; None without a readout), and
    the folders of the pretrained models it reads (``{"vae": DIR, "perception": DIR}``: their
    metrics.json go with a final number into docs/data, :func:`rmpl.archive.archive_pretrained`)."""

    path: Path | None
    state: dict | None
    tcfg: dict
    obs: ObsSettings
    rmp: RmpSettings
    vae: object = None
    perception: object = None
    models: dict = field(default_factory=dict)


def perception_of(src: Source, readout, ev: EvalSettings, progress: bool) -> tuple[object, str]:
    """(what the run's readout slots read when deployed, a note for the log) from its
    ``obs.deploy`` (``eval.privileged=positions`` reads the simulator instead: the readout only
    gives the slots); a set CNN's folder goes into ``src.models``."""
    deploy = src.obs.deploy
    if ev.privileged == "positions" or deploy.source == "readout":
        return readout, ""
    if deploy.source == "padded":  # z's readout refitted on 1..n obstacles
        return padded_readout(src.state, src.vae, readout), "the padded readout"
    from rmpl.perception.set_cnn import perception_for_run

    task = task_config(src.tcfg["env"], pixels=True)  # the run's images and obstacle shapes
    net, where = perception_for_run(
        task, src.rmp.as_dict(), readout.num_slots, deploy.cnn, progress=progress, vae=src.vae,
        vae_path=src.state.get("vae", {}).get("path"),
    )  # fmt: skip
    src.models["perception"] = Path(where)
    return net, f"the set CNN {where}"


def run_eval(cfg: DictConfig, out_dir: Path) -> dict:
    from rmpl.heuristic import HeuristicResidual
    from rmpl.rollout import summarize
    from rmpl.stack import make_stack

    ev, run = EvalSettings.from_cfg(cfg), RunSettings.from_cfg(cfg)
    trials, seed = ev.trials, ev.first_scene
    # the classical tree on a run's perception: a floor that borrows a run's VAE and readout
    borrowed = ev.collision_leaf == "perceived" and ev.policy in ("zero", "oracle")
    if borrowed and not (cfg.run or cfg.checkpoint):
        raise UsageError(
            f"policy={ev.policy} eval.collision_leaf=perceived reads the VAE and perception of a "
            "run=DIR or checkpoint=PATH trained with obs.readout=true; give one"
        )
    torch.set_num_threads(run.threads)
    counts = list(ev.obstacle_counts) if ev.obstacle_counts else [None]
    env_cfg = to_container(cfg.env)
    progress = bool(cfg.trainer.progress)
    sources: list[tuple[Source, object]] = []  # (source, its readout)
    if ev.policy == "learned" or borrowed:
        for p in find_checkpoints(cfg):
            state, tcfg, vae, readout = load_learned(p)
            obs, rmp = run_settings(tcfg, f"checkpoint={p}")  # the run's perception, deployed
            models = {"vae": Path(state["vae"]["path"]).parent} if vae is not None else {}
            sources.append((Source(p, state, tcfg, obs, rmp, vae, models=models), readout))
    else:  # a floor: the policy reads nothing of the observation
        state_obs = ObsSettings(kind="state", relative=True)
        sources.append(
            (Source(None, None, to_container(cfg), state_obs, RmpSettings.from_cfg(cfg)), None)
        )
    with_readout = [readout is not None for _, readout in sources]
    if ev.privileged == "positions" and not all(with_readout):
        raise UsageError(
            "eval.privileged=positions needs policies trained with obs.readout=true (it replaces "
            "the positions their perception reads)"
        )
    if ev.collision_leaf == "perceived" and not all(with_readout):
        raise UsageError(
            "eval.collision_leaf=perceived needs policies trained with obs.readout=true (it "
            "avoids the obstacles their perception reads)"
        )
    perceptions = []
    for src, readout in sources:
        if readout is not None:
            src.perception, note = perception_of(src, readout, ev, progress)
            if note:
                print(
                    f"[rmpl.eval] {src.path}: obs.deploy.source={src.obs.deploy.source} reads {note}"
                )
                perceptions.append(note)
    cells = sorted({grid_cell(s.path) for s, _ in sources if s.path is not None})
    multi_cell = len(cells) > 1
    groups, render_notes = [], []
    for src, _ in sources:
        path, tcfg, obs = src.path, src.tcfg, src.obs
        run_env = env_cfg
        if obs.kind == "vision":
            run_env, notes = render_settings(env_cfg, tcfg["env"])
            for note in notes:
                print(f"[rmpl.eval] {path}: {note}")
            render_notes += [f"{path}: {n}" for n in notes]
        task = task_config(run_env, pixels=obs.kind == "vision")
        moving = task.obstacle_motion != "none"
        if ev.privileged == "positions":
            reading = Reading(truth=True, depth_margin=float(obs.deploy.depth_margin))
        else:
            reading = obs.deployed(moving=moving)
        if obs.readout and obs.deploy.hold and moving:
            print(f"[rmpl.eval] {path}: the obstacles move; every image is read (obs.deploy.hold)")
        leaf = ev.policy == "oracle" or ev.privileged == "leaf" or ev.collision_leaf == "perceived"
        rmp = src.rmp.with_collision() if leaf else src.rmp
        radius = ev.perceived_radius if ev.collision_leaf == "perceived" else None
        for n in counts:
            t = task if n is None else replace(task, num_obstacles=int(n), min_obstacles=None)
            env = make_stack(
                t, rmp=rmp, obs=obs, reading=reading, vae=src.vae, readout=src.perception,
                perceived_radius=radius, seed=seed,
            )  # fmt: skip
            if ev.policy == "learned":
                policy = build_actor(src.state, env, tcfg)
            elif ev.policy == "heuristic":
                policy = HeuristicResidual(action_scale=rmp.action_scale)
            else:  # zero, random; oracle = zero residual on the tree with the collision leaf
                policy = ConstantResidual("zero" if ev.policy == "oracle" else ev.policy, seed)
            tag = (f"seed{tcfg['seed']}_" if path else "") + (f"n{n}_" if n is not None else "")
            per_trial = evaluate_policy(
                env, policy, trials=trials, seed=seed, record_dir=out_dir / "recordings",
                record_all=ev.record, video=ev.video, vae=src.vae, tag=tag,
            )  # fmt: skip
            env.close()
            cell = grid_cell(path) if path else None
            label = (
                f"{ev.policy}"
                + (f" [{cell}]" if cell and multi_cell else "")
                + (f" seed={tcfg['seed']}" if path else "")
                + (f" n={n}" if n is not None else "")
            )
            deploy = asdict(obs.deploy) if obs.readout else None
            groups.append({"checkpoint": str(path) if path else None, "train_seed": tcfg.get("seed"), "num_obstacles": t.num_obstacles,
                           "cell": cell, "label": label, "deploy": deploy, "summary": summarize(per_trial), "per_trial": per_trial})  # fmt: skip
    result = {"experiment": cfg.name, "policy": ev.policy, "eval_seed": seed,
              "scenes": ev.scenes if ev.seed is None else None, **aggregate(groups)}  # fmt: skip
    deploys = [g["deploy"] for g in groups if g["deploy"] is not None]
    if deploys:  # what the runs' perception was deployed as (their obs.deploy)
        unique = [d for i, d in enumerate(deploys) if d not in deploys[:i]]
        result["deploy"] = unique[0] if len(unique) == 1 else unique
    if perceptions:
        result["perception"] = sorted(set(perceptions))
    if ev.privileged != "none":
        result["privileged"] = ev.privileged
    if ev.collision_leaf != "none":
        result["collision_leaf"] = ev.collision_leaf
        result["perceived_radius"] = ev.perceived_radius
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
        {k: g[k] for k in ("checkpoint", "train_seed", "num_obstacles", "cell", "label", "deploy", "summary")}
        for g in groups
    ]  # fmt: skip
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
    if ev.archive and ev.scenes == "test" and ev.seed is None:  # a final number: docs/data/
        runs = sorted({Path(g["checkpoint"]).parent for g in groups if g["checkpoint"]})
        kept = [archive_run(r) for r in runs] if runs else [archive_eval(out_dir)]
        models = {s.path.parent: s.models for s, _ in sources if s.path is not None}
        for r, k in zip(runs, kept):
            if k is not None and models.get(r):
                archive_pretrained(k, models[r])
        for r, k in zip(runs or [out_dir], kept):
            print("[rmpl.eval] " + (f"kept the results of {r} in {k}" if k else
                  f"{r} is not under sweeps/ or outputs/eval/: not kept in docs/data"))  # fmt: skip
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
