"""``python -m rmpl.studies.readout_slots VAE_DIR [--readout readout_n3_s3.pt]``: what a
multi-slot readout reads on images with fewer obstacles than it has slots.

A readout fitted on the 3-obstacle images (:mod:`rmpl.vision.readout`) still outputs three
positions on an image with one or two obstacles. Per obstacle count ``c`` of the VAE's own
collection this prints, over the images with ``c`` obstacles (in-sample for the readout's own
count), for each slot ``s`` the distance from its position to the nearest present obstacle::

    e_s = min_j ||p_hat_s - p_j||          (rms, and the share of images with e_s > 5 cm:
                                            a phantom obstacle the policy will avoid)

and for each present obstacle ``j`` the distance to the nearest slot, ``min_s ||p_j - p_hat_s||``
(an obstacle no slot reads is an obstacle the policy does not see).

Then the same for linear readouts refitted on every count at once, on the 80/20 split by scene
``fit_readout`` scores on (held-out numbers), with each empty slot labelled by a copy of a present
obstacle: ``repeat`` cycles (:func:`rmpl.obs.padding_sources`), ``ordered`` keeps the slots'
order along the segment (:func:`rmpl.obs.ordered_sources`). Their rms against those labels on
3-obstacle images is the price of the refit. And whether the obstacle count is linearly in z: the
held-out accuracy of a multinomial logistic regression of the count on ``[z]`` and on
``[u, u_i u_j]`` (``u`` the standardised z).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from rmpl.vision.probe import ridge_fit, ridge_predict
from rmpl.vision.readout import padded_labels
from rmpl.vision.set_perception import slot_distances

PHANTOM = 0.05  # m


def count_accuracy(feats: torch.Tensor, n: torch.Tensor, train: torch.Tensor) -> float:
    """Held-out accuracy of a multinomial logistic regression of ``n`` on ``feats`` (L-BFGS)."""
    classes, y = torch.unique(n, return_inverse=True)
    lin = torch.nn.Linear(feats.shape[1], len(classes)).double()
    opt = torch.optim.LBFGS(lin.parameters(), max_iter=500)
    x = feats.double()

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(lin(x[train]), y[train])
        loss = loss + 1e-4 * lin.weight.square().sum()
        loss.backward()
        return loss

    opt.step(closure)
    with torch.no_grad():
        return float((lin(x[~train]).argmax(1) == y[~train]).double().mean())


def _rms_cm(e: torch.Tensor) -> str:
    return f"{100 * float(e.square().mean().sqrt()):5.1f}"


def report(pred: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor, title: str) -> None:
    n = mask.sum(1)
    print(f"\n{title}")
    print(
        "  count  images  slot -> nearest obstacle, rms cm (share > 5 cm)   obstacle -> nearest slot, rms cm"
    )
    for c in sorted(set(n.tolist()) - {0}):
        r = n == c
        slot, real = slot_distances(pred[r], obstacles[r], mask[r])
        s = "  ".join(f"{_rms_cm(e)} ({float((e > PHANTOM).double().mean()):4.0%})" for e in slot.T)
        o = " ".join(_rms_cm(e) for e in real[:, :c].T)
        print(f"  {c:5d}  {int(r.sum()):6d}  {s}   {o}")


def main(argv: list[str] | None = None) -> None:
    from rmpl.studies.readout_fits import quadratic
    from rmpl.vision.probe import encode_dataset
    from rmpl.vision.readout import LatentReadout, held_out_scenes, vae_and_collection
    from rmpl.vision.train_vae import scene_ids

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("vae_dir", type=Path)
    ap.add_argument("--readout", default="readout_n3_s3.pt", help="file in VAE_DIR")
    ap.add_argument("--images", type=int, default=0, help="use only the first N images (0: all)")
    a = ap.parse_args(argv)
    vae, data, data_dir = vae_and_collection(a.vae_dir)
    try:
        ro = LatentReadout.load(a.vae_dir / a.readout)
    except ValueError as e:
        print(f"error: --readout: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    k = a.images or len(data)
    z, _ = encode_dataset(vae, data["pixels"][:k])
    z = z.double()
    ob = data["obstacles_pos"][:k].double()
    mask = data["obstacle_mask"][:k].bool()
    n = mask.sum(1)
    s = ro.num_slots
    print(f"{a.vae_dir / a.readout} ({s} slots) on {k} images of {data_dir}")
    _, flat = ro(z)
    report(
        flat.unflatten(-1, (s, 3)), ob, mask, f"the readout as fitted ({ro.metrics.get('counts')})"
    )
    groups = scene_ids(data["goal_pos"][:k])
    held = held_out_scenes(groups)  # fit_readout's split
    rows = n > 0
    for how in ("repeat", "ordered"):
        y = padded_labels(ob, mask, how)[:, :s]
        tr = rows & ~held
        pred = torch.stack([ridge_predict(ridge_fit(z[tr], y[tr, j]), z) for j in range(s)], 1)
        report(
            pred[held],
            ob[held],
            mask[held],
            f"refitted on every count, empty slots {how} (held-out)",
        )
        h3 = held & (n == s)
        err = (pred[h3] - y[h3]).norm(dim=-1)
        print(
            f"  its rms on {s}-obstacle images, per slot (cm): "
            + " ".join(_rms_cm(e) for e in err.T)
        )
    train = ~held[rows]
    u = (z - z[~held].mean(0)) / z[~held].std(0)
    print(f"\nobstacle count from z, held-out accuracy: linear {count_accuracy(z[rows], n[rows], train):.0%}, "
          f"quadratic {count_accuracy(quadratic(u[rows]), n[rows], train):.0%} "
          f"(chance {float(torch.bincount(n[rows]).max()) / int(rows.sum()):.0%})")  # fmt: skip


if __name__ == "__main__":
    main()
