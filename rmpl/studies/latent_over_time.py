"""``python -m rmpl.studies.latent_over_time [--vae PATH] [--episodes N]``: does the latent place
the obstacle worse once the arm moves?

A question from docs/learning.md (session 4): the frozen encoder sees the arm too, so its
latent ``z`` may lose the obstacle when the arm passes in front of it, exactly when precision
matters. This study measures it on the policy's own kind of episodes: ``N`` scenes of the
``rpl_single`` task (held-out seeds), the RMPflow baseline driving the arm (zero residual), and
a linear probe (the pretraining's ridge probe on ``[z, 1]``, fit on the first 70 % of the scenes, R^2 on the
rest) of the obstacle position and of the goal from

* ``z`` at reset (t = 0: the arm in its start pose), and
* ``z`` at control steps 10, 25 and 39 of the same episodes (the arm on its way).

If the arm's motion hid the obstacle, the second R^2 would be lower. Prints a table (one row per
coordinate); ``--json PATH`` also writes it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

STEPS = (10, 25, 39)
NAMES = ("obstacle x", "obstacle y", "obstacle z", "goal x", "goal y", "goal z")


def probe_r2(z: np.ndarray, y: np.ndarray, train_frac: float = 0.7) -> np.ndarray:
    """Held-out R^2 per column of ``y`` of the pretraining's linear probe
    (:func:`rmpl.vision.probe.linear_probe`, ridge 1e-3 on ``[z, 1]``) fit on the first
    ``train_frac`` of the rows (rows are scenes in order, so the split is by scene)."""
    from rmpl.vision.probe import linear_probe

    z, y = torch.as_tensor(z), torch.as_tensor(y)
    k = int(train_frac * len(z))
    return linear_probe(z[:k], y[:k], z[k:], y[k:]).numpy()


def _targets(td) -> np.ndarray:
    return np.r_[td["obstacles"].numpy()[1:4], td["goal_pos"].numpy()]  # slot 0 position, goal


def collect(env, episodes: int) -> tuple[dict, dict]:
    """``({"reset": z, "moving": z}, {"reset": y, "moving": y})`` over ``episodes`` scenes."""
    z = {"reset": [], "moving": []}
    y = {"reset": [], "moving": []}
    zero = torch.zeros(env.action_spec.shape)
    for _ in range(episodes):
        td = env.reset()
        z["reset"].append(td["z"].numpy().copy())
        y["reset"].append(_targets(td))
        for k in range(max(STEPS) + 1):
            td["action"] = zero
            td = env.step(td)["next"]
            if bool(td["done"]):
                break
            if k in STEPS:
                z["moving"].append(td["z"].numpy().copy())
                y["moving"].append(_targets(td))
    return {k: np.asarray(v) for k, v in z.items()}, {k: np.asarray(v) for k, v in y.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m rmpl.studies.latent_over_time")
    p.add_argument(
        "--vae", type=Path, default=None, help="vae.pt (default: rpl_single's cached VAE)"
    )
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--seed", type=int, default=123)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    if args.episodes < 10:
        p.error("--episodes must be at least 10")

    from hydra import compose, initialize_config_dir

    from rmpl.config import CONF_DIR, to_container
    from rmpl.stack import make_stack, task_config
    from rmpl.vision.cache import resolve_vae
    from rmpl.vision.vae import load_vae

    torch.set_num_threads(1)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=rpl_single"])
    task = task_config(to_container(cfg.env), pixels=True)
    if args.vae is not None:
        if not args.vae.is_file():
            p.error(f"--vae {args.vae}: no such file")
        vae, _ = load_vae(args.vae)
    else:
        vae, _ = resolve_vae(cfg, task)
    env = make_stack(
        task, rmp=to_container(cfg.rmp), obs_kind="vision", relative=False, vae=vae, seed=args.seed
    )
    z, y = collect(env, args.episodes)
    env.close()
    out = {k: dict(zip(NAMES, map(float, probe_r2(z[k], y[k])))) for k in z}
    out["rows"] = {k: len(z[k]) for k in z}
    print(f"{'held-out R^2':<12}{'z at reset':>12}{'z, arm moving':>15}")
    for name in NAMES:
        print(f"{name:<12}{out['reset'][name]:>12.2f}{out['moving'][name]:>15.2f}")
    print(f"rows: {out['rows']['reset']} at reset, {out['rows']['moving']} while moving")
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
