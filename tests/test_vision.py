"""The visual latent model: beta-VAE, training, probe, figures, frozen-encoder transform."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from PIL import Image
from tensordict import TensorDict

from rmpl.vision.dataset import load_dataset, save_dataset
from rmpl.vision.figures import reconstruction_grid, traversal_grid
from rmpl.vision.probe import (
    encode_dataset,
    linear_probe,
    mlp_probe,
    probe_vae,
    r2_score,
    ridge_fit,
    ridge_predict,
)
from rmpl.vision.toy_scene import render_sphere_dataset
from rmpl.vision.train_vae import evaluate, scene_ids, split_indices, train_vae
from rmpl.vision.transform import FrozenEncoder, VAEEncoderTransform
from rmpl.vision.vae import (
    BetaSchedule,
    BetaVAE,
    CheckpointError,
    background_image,
    kl_per_dim,
    load_vae,
    pixel_weights,
    save_vae,
    to_float_image,
    vae_loss,
)

CONF = str(Path(__file__).resolve().parent.parent / "conf")


@pytest.fixture(autouse=True)
def _one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def spheres():
    """400 real MuJoCo renders of a red sphere at a known random position (plain floor)."""
    return render_sphere_dataset(400, 64, seed=0, radius=0.1, checker=False)


def _randomised_bn(vae: BetaVAE, seed: int = 0) -> BetaVAE:
    """Non-trivial BatchNorm statistics and affine parameters, so folding them is tested."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in vae.modules():
            if isinstance(m, (torch.nn.BatchNorm1d, torch.nn.BatchNorm2d)):
                n = m.num_features
                m.running_mean.copy_(torch.randn(n, generator=g) * 0.3)
                m.running_var.copy_(torch.rand(n, generator=g) + 0.5)
                m.weight.copy_(torch.randn(n, generator=g))  # includes negative scales
                m.bias.copy_(torch.randn(n, generator=g) * 0.2)
    return vae.eval()


# -- model ------------------------------------------------------------------------------------
def test_image_conversion_uint8_hwc_and_float_chw():
    x = torch.randint(0, 256, (2, 5, 64, 64, 3), dtype=torch.uint8)
    f = to_float_image(x)
    assert f.shape == (10, 3, 64, 64) and f.dtype == torch.float32 and f.is_contiguous()
    assert torch.equal(f[7, 1], x.reshape(10, 64, 64, 3)[7, :, :, 1].float() / 255.0)
    assert to_float_image(x[0, 0]).shape == (1, 3, 64, 64)
    assert torch.equal(to_float_image(f), f)
    with pytest.raises(ValueError, match="H, W, 3"):
        to_float_image(torch.zeros(64, 3, 64, dtype=torch.uint8))
    with pytest.raises(TypeError):
        to_float_image(torch.zeros(1, 3, 64, 64, dtype=torch.int32))


@pytest.mark.parametrize("size", [64, 128])
def test_vae_shapes_and_ranges(size):
    torch.manual_seed(0)
    vae = BetaVAE(image_size=size, latent_dim=8)
    assert vae.feat_side == size // 32
    x = torch.randint(0, 256, (4, size, size, 3), dtype=torch.uint8)
    logits, mu, log_std, z = vae(x)
    assert logits.shape == (4, 3, size, size)
    assert mu.shape == log_std.shape == z.shape == (4, 8)
    assert mu.abs().max() < 1.0  # tanh mean
    img = vae.decode(mu)
    assert img.min() >= 0.0 and img.max() <= 1.0
    convs = [m for m in vae.encoder if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [6, 32, 64, 128, 256]
    with pytest.raises(ValueError, match="image_size"):
        vae.encode(torch.zeros(1, 32, 32, 3, dtype=torch.uint8))
    with pytest.raises(ValueError, match="multiple of 32"):
        BetaVAE(image_size=48)


def test_kl_matches_torch_distributions():
    g = torch.Generator().manual_seed(1)
    mu, log_std = torch.randn(50, 6, generator=g), torch.randn(50, 6, generator=g)
    q = torch.distributions.Normal(mu, log_std.exp())
    p = torch.distributions.Normal(torch.zeros_like(mu), torch.ones_like(mu))
    torch.testing.assert_close(kl_per_dim(mu, log_std), torch.distributions.kl_divergence(q, p))
    assert torch.all(kl_per_dim(torch.zeros(3), torch.zeros(3)) == 0)


def test_reconstruction_term_is_bernoulli_nll_summed_per_image():
    torch.manual_seed(0)
    vae = _randomised_bn(BetaVAE(64, 4))
    x = torch.randint(0, 256, (3, 64, 64, 3), dtype=torch.uint8)
    loss, parts = vae_loss(vae, x, beta=0.0, sample=False)
    with torch.no_grad():
        mu, _ = vae.encode(x)
        p = vae.decode(mu).double()
    t = to_float_image(x).double()
    nll = -(t * p.log() + (1 - t) * (1 - p).log()).flatten(1).sum(1).mean()
    assert math.isclose(float(parts["recon"]), float(nll), rel_tol=1e-4)
    assert math.isclose(float(loss.detach()), float(nll), rel_tol=1e-4)  # beta = 0: loss is recon


def _floor_with_object(n: int = 4, seed: int = 0) -> torch.Tensor:
    """uint8 (n, 64, 64, 3): a grey checker floor, a moving white 30x10 'arm' block (rows 10-39)
    and a 3x3 red 'goal' (below it)."""
    g = torch.Generator().manual_seed(seed)
    yy, xx = torch.meshgrid(torch.arange(64), torch.arange(64), indexing="ij")
    floor = torch.where(((yy // 8 + xx // 8) % 2) == 0, 100, 140).to(torch.uint8)
    x = floor[None, :, :, None].repeat(n, 1, 1, 3)
    for i in range(n):
        x[i, 10:40, 6 * i : 6 * i + 10] = 235  # white, unsaturated; moves 6 px an image
        r, c = (
            torch.randint(45, 58, (1,), generator=g).item(),
            torch.randint(0, 61, (1,), generator=g).item(),
        )
        x[i, r : r + 3, c : c + 3] = torch.tensor([230, 20, 20], dtype=torch.uint8)
    return x


def test_weighted_reconstruction_is_plain_at_weight_one_and_upweights_objects():
    torch.manual_seed(0)
    vae = _randomised_bn(BetaVAE(64, 4))
    x = _floor_with_object(3)
    plain, parts = vae_loss(vae, x, beta=0.5, sample=False)
    for w in (None, torch.ones(3, 1, 64, 64), pixel_weights(x, "saturation", scale=0.0)):
        loss, p2 = vae_loss(vae, x, beta=0.5, sample=False, weight=w)
        assert torch.equal(loss, plain) and torch.equal(p2["recon"], parts["recon"])
    assert pixel_weights(x, "none", scale=10.0) is None
    # saturation: exactly the 9 red pixels per image get 1 + scale; floor and white block get 1
    w = pixel_weights(x, "saturation", scale=10.0, threshold=0.2)
    assert w.shape == (3, 1, 64, 64)
    assert torch.equal((w == 11.0).flatten(1).sum(1), torch.tensor([9, 9, 9]))
    assert set(w.unique().tolist()) == {1.0, 11.0}
    # background: the median of many images is the floor; the block and the goal differ from it
    bg = background_image(_floor_with_object(9, seed=1))
    wb = pixel_weights(x, "background", scale=10.0, threshold=0.1, background=bg)
    assert torch.equal((wb == 11.0).flatten(1).sum(1), torch.tensor([300 + 9] * 3))
    # the weighted term is sum_p w_p BCE_p (the same w for the three channels)
    loss, p3 = vae_loss(vae, x, beta=0.0, sample=False, weight=w)
    with torch.no_grad():
        logits = vae.decode_logits(vae.encode(x)[0])
    t = to_float_image(x)
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, t, reduction="none")
    assert math.isclose(float(p3["recon"]), float((bce * w).flatten(1).sum(1).mean()), rel_tol=1e-5)
    obj = (w == 11.0).expand_as(bce)
    gain = float(p3["recon"] - parts["recon"])
    assert math.isclose(gain, float(10.0 * bce[obj].sum() / 3), rel_tol=1e-4)
    # saturation_shadow: the red pixels plus a 4x4 shadow (floor darkened by 60/255 > threshold/2);
    # the white block is brighter than the floor, not darker, and stays at 1
    xs = x.clone()
    xs[:, 50:54, 40:44] -= 60
    ws = pixel_weights(xs, "saturation_shadow", scale=10.0, threshold=0.2, background=bg)
    assert torch.equal((ws == 11.0).flatten(1).sum(1), torch.tensor([9 + 16] * 3))
    assert torch.all(ws[:, :, 50:54, 40:44] == 11.0)
    with pytest.raises(ValueError, match="background image"):
        pixel_weights(x, "background", scale=1.0)
    with pytest.raises(ValueError, match="background image"):
        pixel_weights(x, "saturation_shadow", scale=1.0)
    with pytest.raises(ValueError, match="kind"):
        pixel_weights(x, "edges", scale=1.0)


def test_free_bits_floor_the_kl_per_dimension():
    torch.manual_seed(0)
    vae = _randomised_bn(BetaVAE(64, 4))
    x = _floor_with_object(8)
    plain, parts = vae_loss(vae, x, beta=1.0, sample=False)
    with torch.no_grad():
        mu, ls = vae.encode(x)
    kl_d = kl_per_dim(mu, ls).mean(0)
    lam = float(kl_d.max()) + 1.0  # above every dimension: the KL term is the constant d lam
    fb, p2 = vae_loss(vae, x, beta=1.0, sample=False, free_bits=lam)
    assert torch.equal(p2["kl"], parts["kl"])  # reported KL stays the plain one
    assert math.isclose(float(fb.detach() - p2["recon"]), 4 * lam, abs_tol=1e-2)  # float32 sums
    mid = float(kl_d.median())
    fb2, _ = vae_loss(vae, x, beta=1.0, sample=False, free_bits=mid)
    kl_fb = float(kl_d.clamp_min(mid).sum())
    assert kl_fb > float(kl_d.sum()) + 1e-3  # the floor lifts the smaller dimensions
    assert math.isclose(float(fb2.detach() - parts["recon"]), kl_fb, abs_tol=1e-2)


def test_beta_schedules():
    lin = BetaSchedule(beta_max=4.0, anneal_steps=100, kind="linear")
    assert lin(0) == 0.0 and lin(50) == 2.0 and lin(100) == 4.0 and lin(10_000) == 4.0
    sig = BetaSchedule(beta_max=4.0, anneal_steps=100, kind="sigmoid")
    vals = [sig(t) for t in range(0, 101)]
    assert vals[0] < 0.03 and math.isclose(vals[50], 2.0) and vals[100] == 4.0
    assert all(b >= a for a, b in zip(vals, vals[1:]))
    cyc = BetaSchedule(beta_max=1.0, anneal_steps=100, kind="cyclical", n_cycles=4, ratio=0.5)
    assert cyc(0) == 0.0 and cyc(25) == 0.0 and cyc(20) == 1.0 and cyc(35) == pytest.approx(0.8)
    assert BetaSchedule(beta_max=2.0, kind="constant")(0) == 2.0
    with pytest.raises(ValueError, match="kind"):
        BetaSchedule(kind="cosine")


# -- checkpoints ------------------------------------------------------------------------------
def test_checkpoint_round_trip_and_refusals(tmp_path):
    torch.manual_seed(0)
    vae = _randomised_bn(BetaVAE(64, 8))
    meta = {"camera": {"name": "front", "fovy": 45.0}, "env": {"image_size": 64},
            "train": {"val_loss": np.float32(1.5), "steps": 10}}  # fmt: skip
    path = save_vae(tmp_path / "vae.pt", vae, meta)
    loaded, m = load_vae(path, expect_image_size=64, expect_latent_dim=8)
    assert m["camera"] == {"name": "front", "fovy": 45.0} and m["train"]["val_loss"] == 1.5
    x = torch.randint(0, 256, (5, 64, 64, 3), dtype=torch.uint8)
    with torch.no_grad():
        assert torch.equal(vae.encode(x)[0], loaded.encode(x)[0])
        assert torch.equal(vae.encode(x)[1], loaded.encode(x)[1])
    with pytest.raises(ValueError, match="image_size mismatch.*64x64.*128x128"):
        load_vae(path, expect_image_size=128)
    with pytest.raises(ValueError, match="latent_dim mismatch.*latent_dim=8.*latent_dim=16"):
        load_vae(path, expect_latent_dim=16)
    raw = path.read_bytes()
    (tmp_path / "cut.pt").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_vae(tmp_path / "cut.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_vae(tmp_path / "junk.pt")
    torch.save({"state_dict": {}}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not an rmpl beta-VAE checkpoint"):
        load_vae(tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_vae(tmp_path / "missing.pt")
    with pytest.raises(TypeError, match="plain data"):
        save_vae(tmp_path / "bad.pt", vae, {"obj": object()})


# -- training, probe, figures -----------------------------------------------------------------
def test_split_is_a_partition():
    tr, va = split_indices(103, 0.1, seed=3)
    assert len(va) == 11 and len(tr) == 92
    assert sorted(torch.cat([tr, va]).tolist()) == list(range(103))
    assert torch.equal(split_indices(103, 0.1, seed=3)[1], va)


def test_scene_split_holds_out_whole_scenes():
    # 30 scenes of 20 images (the collection's episodes), identified by their goal
    goals = torch.randn(30, 3).repeat_interleave(20, 0)
    groups = scene_ids(goals)
    assert len(torch.unique(groups)) == 30
    tr, va = split_indices(600, 0.1, seed=1, groups=groups)
    assert sorted(torch.cat([tr, va]).tolist()) == list(range(600))
    assert not set(groups[tr].tolist()) & set(groups[va].tolist())  # no scene on both sides
    assert len(va) == 60  # 3 whole scenes
    assert not torch.equal(split_indices(600, 0.1, seed=2, groups=groups)[1], va)
    with pytest.raises(ValueError, match="one entry per image"):
        split_indices(600, 0.1, seed=1, groups=groups[:10])


def test_training_reduces_loss_on_rendered_images(spheres):
    px = spheres["pixels"]
    model, hist = train_vae(px, latent_dim=8, beta_max=1.0, steps=40, batch_size=32,
                            seed=0, num_threads=1, progress=False)  # fmt: skip
    val = px[hist["val_idx"]]
    torch.manual_seed(0)
    fresh = BetaVAE(64, 8)
    fresh.train()
    with torch.no_grad():  # BN statistics of the data, so the comparison is fair
        fresh.encode(px[hist["train_idx"]])
    before, after = evaluate(fresh, val, beta=1.0), evaluate(model, val, beta=1.0)
    assert after["recon"] < before["recon"] - 300  # nats per image (observed ~600)
    assert hist["steps"] == 40 and len(hist["val_loss"]) == hist["epochs"]
    assert not set(hist["train_idx"].tolist()) & set(hist["val_idx"].tolist())
    assert not model.training


def test_linear_probe_identities():
    g = torch.Generator().manual_seed(0)
    z = torch.randn(400, 5, generator=g)
    w = torch.randn(5, 2, generator=g)
    y = z @ w + 0.3
    r2 = linear_probe(z[:300], y[:300], z[300:], y[300:], lam=1e-9)
    torch.testing.assert_close(r2, torch.ones(2, dtype=torch.float64))
    noise = torch.randn(400, 2, generator=g)
    assert linear_probe(z[:300], noise[:300], z[300:], noise[300:]).max() < 0.1
    # a constant prediction at the held-out mean scores exactly 0
    assert torch.allclose(r2_score(y, y.mean(0).expand_as(y)), torch.zeros(2, dtype=torch.float64))
    wf = ridge_fit(z, y, lam=0.0)
    torch.testing.assert_close(wf[:-1].float(), w, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(float(wf[-1, 0]), 0.3, atol=1e-4, rtol=1e-4)


def test_probe_uses_held_out_images_and_masks(spheres):
    torch.manual_seed(0)
    vae = BetaVAE(64, 8)
    vae.train()
    with torch.no_grad():
        vae.encode(spheres["pixels"][:200])
    data = spheres.clone()
    mask = data["obstacle_mask"].clone()
    mask[:, 1] = torch.arange(len(mask)) % 2 == 0  # slot 1 present in half of the images
    data["obstacle_mask"] = mask
    tr, va = split_indices(len(data), 0.25, seed=0)
    out = probe_vae(vae, data, tr, va)
    assert out["n_train"] == 300 and out["n_val"] == 100
    assert {"r2/obstacles_pos/0", "r2/obstacles_pos/1", "r2/goal_pos"} <= out.keys()
    assert "r2/obstacles_pos/2" not in out  # slot 2 never present
    # the single-obstacle probe: fit and scored on the images with one obstacle (odd indices)
    mu = encode_dataset(vae, data["pixels"])[0]
    one_tr, one_va = tr[tr % 2 == 1], va[va % 2 == 1]
    pos = data["obstacles_pos"][:, 0]
    ref = linear_probe(mu[one_tr], pos[one_tr], mu[one_va], pos[one_va])
    assert math.isclose(out["r2/obstacle_single"], float(ref.mean()), rel_tol=1e-6, abs_tol=1e-9)
    # its half extents, probed the same way when the dataset has them
    assert "r2/obstacle_single_size" not in out
    data["obstacles_size"] = torch.rand(len(data), 3, 3, generator=torch.Generator().manual_seed(1))
    size = data["obstacles_size"][:, 0]
    ref_size = linear_probe(mu[one_tr], size[one_tr], mu[one_va], size[one_va])
    got = probe_vae(vae, data, tr, va)["r2/obstacle_single_size"]
    assert math.isclose(got, float(ref_size.mean()), rel_tol=1e-6, abs_tol=1e-9)
    # the training-scene score: the same ridge fit, scored on its own images (1 - SSE/SST there)
    w = ridge_fit(mu[one_tr], pos[one_tr])
    res = (pos[one_tr] - ridge_predict(w, mu[one_tr])).double()
    fit = 1 - res.square().sum(0) / (pos[one_tr] - pos[one_tr].mean(0)).double().square().sum(0)
    assert math.isclose(out["r2_train/obstacle_single"], float(fit.mean()), rel_tol=1e-6)
    # on its own images a least-squares fit is never worse than the mean: R^2 >= 0
    assert out["r2_train/goal_pos"] >= -1e-9 and out["r2_train/obstacle_single"] >= -1e-9
    assert len(out["kl_per_dim"]) == 8 and 0 <= out["active_dims"] <= 8
    assert 0.0 < out["recon_mse"] < 1.0 and out["recon_bce"] > 0
    with pytest.raises(ValueError, match="share"):
        probe_vae(vae, data, tr, torch.cat([va, tr[:1]]))


@pytest.mark.slow
def test_probe_finds_sphere_position_after_short_training():
    """Lateral (image-horizontal) sphere position is linearly decodable from z on held-out
    images after ~2 minutes of training; far better than from an untrained encoder."""
    data = render_sphere_dataset(1000, 64, seed=1, radius=0.1, checker=False)
    model, hist = train_vae(data["pixels"], latent_dim=16, beta_max=1.0, epochs=5, batch_size=32,
                            seed=0, num_threads=1, progress=False)  # fmt: skip
    out = probe_vae(model, data, hist["train_idx"], hist["val_idx"])
    torch.manual_seed(0)
    fresh = BetaVAE(64, 16)
    fresh.train()
    with torch.no_grad():
        fresh.encode(data["pixels"][hist["train_idx"]])
    base = probe_vae(fresh, data, hist["train_idx"], hist["val_idx"])
    assert out["r2/obstacles_pos/0/y"] > 0.6
    assert out["r2/obstacles_pos/0"] > base["r2/obstacles_pos/0"] + 0.2


def test_figures_are_written(tmp_path, spheres):
    torch.manual_seed(0)
    vae = _randomised_bn(BetaVAE(64, 4))
    p1 = reconstruction_grid(vae, spheres["pixels"][:16], tmp_path / "rec.png", n=8, rows=2)
    im = np.asarray(Image.open(p1))
    assert im.shape == (2 * (4 * 66 + 2), 2 * (8 * 66 + 2), 3)
    # the first tile is the first input image, upscaled x2
    assert np.array_equal(im[4:132:2, 4:132:2], spheres["pixels"][0].numpy())
    p2 = traversal_grid(
        vae, spheres["pixels"][0], tmp_path / "trav.png", kl_per_dim=[0.1, 2, 0.5, 1]
    )
    assert Image.open(p2).size[1] == 2 * (4 * 66 + 2)


def test_dataset_round_trip(tmp_path, spheres):
    save_dataset(spheres[:20], tmp_path / "ds")
    back = load_dataset(tmp_path / "ds")
    assert back.batch_size == torch.Size([20])
    assert torch.equal(back["pixels"], spheres["pixels"][:20])
    assert torch.equal(back["obstacle_mask"], spheres["obstacle_mask"][:20])
    with pytest.raises(ValueError, match="pixels"):
        save_dataset(TensorDict({"pixels": torch.zeros(3, 8, 8, 3)}, [3]), tmp_path / "bad")
    with pytest.raises(FileNotFoundError):
        load_dataset(tmp_path / "nothing")


# -- frozen encoder transform -----------------------------------------------------------------
def test_frozen_encoder_matches_vae_with_folded_batchnorm():
    torch.manual_seed(0)
    vae = _randomised_bn(BetaVAE(64, 6))
    enc = FrozenEncoder(vae)
    for b in (1, 5):  # batch 1 runs the native-conv path, batch 5 oneDNN
        x = torch.randint(0, 256, (b, 64, 64, 3), dtype=torch.uint8)
        with torch.no_grad():
            mu, ls = vae.encode(x)
        mu2, ls2 = enc(x, with_log_std=True)
        torch.testing.assert_close(mu2, mu, atol=1e-5, rtol=1e-4)
        torch.testing.assert_close(ls2, ls, atol=1e-5, rtol=1e-4)
    x = torch.randint(0, 256, (2, 3, 64, 64, 3), dtype=torch.uint8)
    assert enc(x).shape == (2, 3, 6)
    assert not any(p.requires_grad for p in enc.parameters())
    assert vae.encoder[0].weight.requires_grad  # the original is left trainable


def test_transform_on_the_real_env():
    from torchrl.envs import TransformedEnv
    from torchrl.envs.utils import check_env_specs

    from rmpl.env import make_env

    torch.manual_seed(0)
    vae = _randomised_bn(BetaVAE(64, 8))
    env = TransformedEnv(make_env(seed=0, image_size=64), VAEEncoderTransform(vae))
    check_env_specs(env, seed=0)
    spec = env.observation_spec["z"]
    assert spec.shape == (8,) and spec.dtype == torch.float32
    assert float(spec.space.low.min()) == -1.0 and float(spec.space.high.max()) == 1.0
    td = env.rollout(5)
    assert td["next", "z"].shape == (5, 8) and td["pixels"].shape == (5, 64, 64, 3)
    # batched tensordicts: encoding the stacked images at once gives the per-step latents
    enc = env.transform
    again = enc(td["next"].select("pixels").clone())
    torch.testing.assert_close(again["z"], td["next", "z"], atol=1e-5, rtol=1e-4)
    with torch.no_grad():
        torch.testing.assert_close(
            vae.encode(td["next", "pixels"])[0], td["next", "z"], atol=1e-5, rtol=1e-4
        )

    env2 = TransformedEnv(
        make_env(seed=0, image_size=64), VAEEncoderTransform(vae, del_pixels=True, use_mean=False)
    )
    check_env_specs(env2, seed=0)
    assert "pixels" not in env2.observation_spec.keys() and "pixels" not in env2.reset().keys()

    with pytest.raises(ValueError, match="image_size mismatch"):
        bad = TransformedEnv(make_env(seed=0, image_size=64), VAEEncoderTransform(BetaVAE(128, 8)))
        _ = bad.observation_spec


# -- cache keys -------------------------------------------------------------------------------
def test_cache_key_covers_training_settings_and_dataset_key_only_the_images():
    from rmpl.env import TaskConfig
    from rmpl.settings import VisionSettings
    from rmpl.vision.cache import cache_dir, dataset_dir
    from rmpl.vision.cache import vae_settings as typed

    def vae_settings(task, vision: dict):  # from a vision config, as the entry points decode it
        return typed(task, VisionSettings.from_dict(vision))

    base = {"latent_dim": 16, "beta_max": 1.0, "anneal_steps": 1000, "epochs": 15,
            "batch_size": 128, "lr": 1e-3, "dataset_size": 30000, "episode_length": 20,
            "ou_theta": 0.15, "ou_sigma": 0.6, "recon_weight": "saturation",
            "weight_scale": 20.0, "weight_threshold": 0.2, "free_bits": 0.0}  # fmt: skip
    task = TaskConfig()
    s0 = vae_settings(task, base)
    for k, v in [("recon_weight", "background"), ("weight_scale", 5.0), ("free_bits", 0.5),
                 ("weight_threshold", 0.3), ("beta_max", 0.1), ("lr", 3e-4), ("epochs", 4),
                 ("batch_size", 64), ("latent_dim", 32), ("label_weight", 100.0)]:  # fmt: skip
        s = vae_settings(task, {**base, k: v})
        assert cache_dir(s) != cache_dir(s0), k  # a new model setting never reuses a cached VAE
        assert dataset_dir(s) == dataset_dir(s0), k  # ... but reuses the collected images
    s = vae_settings(task, {**base, "dataset_size": 1000})
    assert dataset_dir(s) != dataset_dir(s0) and cache_dir(s) != cache_dir(s0)
    # shadows change the images; without them the key is the one cached before the option existed
    s = vae_settings(TaskConfig(shadows=True), base)
    assert dataset_dir(s) != dataset_dir(s0) and cache_dir(s) != cache_dir(s0)
    assert "shadows" not in s0
    # settings at their default that older caches lack leave the key alone
    assert cache_dir(vae_settings(task, {**base, "label_weight": 0.0})) == cache_dir(s0)
    # every spelling of the plain loss is one key, also a config from before the options existed
    plain = {k: v for k, v in base.items() if k not in ("recon_weight", "weight_scale",
                                                        "weight_threshold", "free_bits")}  # fmt: skip
    keys = {cache_dir(vae_settings(task, {**base, "recon_weight": "none"})),
            cache_dir(vae_settings(task, {**base, "weight_scale": 0.0})),
            cache_dir(vae_settings(task, plain))}  # fmt: skip
    assert len(keys) == 1


def test_mlp_probe_reads_what_a_linear_probe_cannot():
    g = torch.Generator().manual_seed(0)
    z = torch.rand(3000, 4, generator=g) * 2 - 1
    y = torch.stack([z[:, 0] ** 2, (3 * z[:, 1]).sin()], 1)  # nonlinear, zero linear signal
    lin = linear_probe(z[:2500], y[:2500], z[2500:], y[2500:])
    mlp = mlp_probe(z[:2500], y[:2500], z[2500:], y[2500:], steps=1500)
    assert float(lin[0]) < 0.05  # z0^2 has no linear component on a symmetric range
    assert float(mlp.min()) > 0.9
    noise = torch.randn(3000, 1, generator=g)  # and it does not invent signal from noise
    assert float(mlp_probe(z[:2500], noise[:2500], z[2500:], noise[2500:], steps=500)[0]) < 0.1


def test_reprobe_reproduces_the_pretrain_split_and_adds_mlp_probes(tmp_path):
    from rmpl.pretrain import pretrain
    from rmpl.settings import VisionSettings, task_config
    from rmpl.vision.cache import vae_settings
    from rmpl.vision.probe import reprobe

    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("config", overrides=["debug=smoke", "vision.dataset_size=256"])
    task = task_config(OmegaConf.to_container(cfg.env, resolve=True), pixels=True)
    vision = VisionSettings.from_dict({**OmegaConf.to_container(cfg.vision), "num_threads": 1})
    settings = vae_settings(task, vision)
    first = pretrain(task, OmegaConf.to_container(cfg.rmp, resolve=True), vision,
                     out_dir=tmp_path / "vae", settings=settings, progress=False)  # fmt: skip
    again = reprobe(tmp_path / "vae")
    for k in ("r2/goal_pos", "n_train", "n_val", "recon_mse"):
        assert again[k] == pytest.approx(first[k])  # the same model, the same held-out scenes
    saved = json.loads((tmp_path / "vae" / "metrics.json").read_text())
    assert "r2_mlp/goal_pos" in saved and "view/goal_pos" in saved
    # (on this tiny set R^2 is ill-conditioned: one held-out scene; only its presence is checked)
    assert isinstance(saved["view/obstacle_single_with_shadow"], float)


def test_a_fit_that_reuses_a_dataset_reports_what_collecting_it_took(tmp_path):
    """The pretraining clock (the results' compute): a VAE fitted on a dataset another fit
    collected reports that collection's recorded wall-clock, not the time spent loading it."""
    from rmpl.pretrain import pretrain
    from rmpl.settings import VisionSettings, task_config
    from rmpl.vision.cache import vae_settings
    from rmpl.vision.dataset import collection_time

    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("config", overrides=["debug=smoke", "vision.dataset_size=64"])
    task = task_config(OmegaConf.to_container(cfg.env, resolve=True), pixels=True)
    vision = VisionSettings.from_dict({**OmegaConf.to_container(cfg.vision), "num_threads": 1,
                                       "epochs": 1})  # fmt: skip
    rmp, data = OmegaConf.to_container(cfg.rmp, resolve=True), tmp_path / "data"
    fit = {"settings": vae_settings(task, vision), "data_dir": data, "progress": False}
    first = pretrain(task, rmp, vision, out_dir=tmp_path / "a", **fit)
    assert not first["collect_reused"] and first["collect_s"] > 0
    assert collection_time(data) == pytest.approx(first["collect_s"])
    again = pretrain(task, rmp, vision, out_dir=tmp_path / "b", **fit)
    assert again["collect_reused"] and again["collect_s"] == pytest.approx(first["collect_s"])
    (tmp_path / "data.time.json").unlink()  # a dataset collected before collections were clocked
    assert pretrain(task, rmp, vision, out_dir=tmp_path / "c", **fit)["collect_s"] is None


def test_camera_features_are_the_pinhole_projection():
    from rmpl.vision.probe import camera_features

    cam, target = (1.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    axis = torch.tensor([[-0.5, 0.0, -0.5]]) + torch.tensor(cam)  # on the optical axis
    f = camera_features(axis, torch.tensor([0.1]), cam, target)
    assert f[0, :2].abs().max() < 1e-6
    assert float(f[0, 2]) == pytest.approx(0.1 / math.sqrt(0.5))
    # 0.2 m to the camera's right (world +y when looking along -x) at the same depth: x_c/z_c
    right = axis + torch.tensor([[0.0, 0.2, 0.0]])
    f = camera_features(right, torch.tensor([0.1]), cam, target)
    assert float(f[0, 0]) == pytest.approx(0.2 / math.sqrt(0.5), rel=1e-5)
    assert abs(float(f[0, 1])) < 1e-6


def test_position_head_puts_the_labels_into_the_latent():
    """label_weight > 0: z (the latent mean) carries the labelled position linearly on held-out
    images; the same training without the head does not (a 3x3 goal on a 64x64 image)."""
    from rmpl.vision.probe import linear_probe
    from rmpl.vision.train_vae import train_vae

    n = 400
    x = _floor_with_object(n, seed=3)
    red = (x[..., 0] > 200) & (x[..., 1] < 50)
    rows = torch.arange(64, dtype=torch.float32)
    pos = torch.stack(  # the goal's pixel centre (row, column)
        [
            (red.any(2) * rows).sum(1) / red.any(2).sum(1),
            (red.any(1) * rows).sum(1) / red.any(1).sum(1),
        ],
        1,
    )
    r2 = {}
    for lw in (0.0, 50.0):
        m, h = train_vae(x, latent_dim=4, steps=80, batch_size=32, num_threads=1, progress=False,
                         labels=pos, label_weight=lw, seed=0)  # fmt: skip
        with torch.no_grad():
            mu = m.encode(to_float_image(x))[0]
        tr, va = h["train_idx"], h["val_idx"]
        r2[lw] = linear_probe(mu[tr], pos[tr], mu[va], pos[va]).mean().item()
        assert h["label_weight"] == lw
    assert r2[50.0] > 0.6 and r2[50.0] > r2[0.0] + 0.3, r2
    with pytest.raises(ValueError, match="labels"):
        train_vae(x[:64], latent_dim=4, steps=1, batch_size=32, progress=False, label_weight=1.0)


def test_position_labels_are_goal_then_obstacle_slots_masked_where_empty():
    from rmpl.pretrain import position_labels

    g = torch.Generator().manual_seed(0)
    data = {
        "goal_pos": torch.rand(4, 3, generator=g),
        "obstacles_pos": torch.rand(4, 3, 3, generator=g),
        "obstacle_mask": torch.tensor(
            [[1, 0, 0], [1, 1, 0], [1, 1, 1], [0, 0, 0]], dtype=torch.bool
        ),
    }
    assert position_labels(data, 0.0) == {}
    out = position_labels(data, 5.0)
    assert out["label_weight"] == 5.0 and out["labels"].shape == (4, 12)
    assert torch.equal(out["labels"][:, :3], data["goal_pos"])
    assert torch.equal(out["labels"][1, 6:9], data["obstacles_pos"][1, 1])
    assert out["label_mask"][:, :3].all()
    assert out["label_mask"][:, 3:].sum(1).tolist() == [3, 6, 9, 0]


def test_an_obstacles_shadow_fixes_what_its_own_pixels_leave_open():
    """view_features on synthetic labels (no images needed): random-size obstacles seen from the
    front camera are ambiguous along the view ray; their shadow's image position resolves it."""
    from rmpl.env.scene import Arena, GoalMarker
    from rmpl.vision.probe import view_features

    g = torch.Generator().manual_seed(0)
    n = 3000
    pos = torch.stack([torch.rand(n, generator=g) * 0.35 + 0.3, torch.rand(n, generator=g) * 0.8 - 0.4,
                       torch.rand(n, generator=g) * 0.45 + 0.15], 1)  # fmt: skip
    size = torch.rand(n, 1, generator=g).expand(n, 3) * 0.03 + 0.03
    data = {
        "goal_pos": torch.rand(n, 3, generator=g),
        "obstacle_mask": torch.tensor([[True, False, False]]).expand(n, 3),
        "obstacles_pos": torch.stack([pos, torch.zeros_like(pos), torch.zeros_like(pos)], 1),
        "obstacles_size": torch.stack([size, torch.zeros_like(size), torch.zeros_like(size)], 1),
        "obstacles_shape": torch.zeros(n, 3, dtype=torch.int64),
    }
    out = view_features(data, torch.arange(2500), torch.arange(2500, n), Arena.FRONT_CAM_POS,
                        Arena.FRONT_CAM_TARGET, GoalMarker.RADIUS)  # fmt: skip
    assert out["view/obstacle_single_with_shadow"] > 0.97
    assert out["view/obstacle_single"] < out["view/obstacle_single_with_shadow"] - 0.1


def test_threads_warning_only_when_other_jobs_take_the_cores():
    from rmpl.pretrain import threads_warning

    # 2 cores: this process alone (load ~1) -> no warning; another job beside it -> warning
    assert threads_warning(1.1, cpus=2, threads=2) is None
    msg = threads_warning(2.0, cpus=2, threads=2)
    assert msg and "vision.num_threads=1" in msg and "1.0 of 2 cores" in msg
    assert threads_warning(3.0, cpus=2, threads=1) is None  # one thread never waits on another
    assert threads_warning(2.0, cpus=8, threads=2) is None  # plenty of free cores
