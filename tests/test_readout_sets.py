"""rmpl.studies.readout_sets: set errors, the set loss, and the fits."""

import pytest
import torch

from rmpl.studies.readout_sets import compare, kept_scenes, main, mlp_trunk
from rmpl.vision.set_perception import SetHead, fit_set, set_errors, set_loss


def test_set_errors_measure_misses_and_phantoms():
    ob = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 5.0, 5.0]]])
    mask = torch.tensor([[True, True, False]])  # the third position is not an obstacle
    pred = torch.tensor([[[0.0, 0.3, 0.0], [0.0, 0.0, 0.4], [3.0, 0.0, 0.0]]])
    miss, phantom = set_errors(pred, ob, mask)
    # obstacle 0: nearest slot 0.3 away; obstacle 1: slot 0, sqrt(1 + 0.09) (slot 1: sqrt(1.16))
    assert torch.allclose(miss[0, :2], torch.tensor([0.3, 1.09**0.5]))
    assert torch.isinf(miss[0, 2])
    # slot 2 at x = 3 is 2 from obstacle 1; the absent obstacle at (5, 5, 5) does not count
    assert torch.allclose(phantom[0], torch.tensor([0.3, 0.4, 2.0]))


def test_set_loss_is_the_mean_squared_set_errors_and_ignores_slot_order():
    g = torch.Generator().manual_seed(0)
    ob, pred = torch.randn(40, 3, 3, generator=g), torch.randn(40, 3, 3, generator=g)
    mask = torch.rand(40, 3, generator=g) < 0.6
    mask[:, 0] = True
    miss, phantom = set_errors(pred, ob, mask)
    want = (
        torch.where(mask, miss, 0).square().sum(1) / mask.sum(1) + phantom.square().mean(1)
    ).mean()
    assert torch.allclose(set_loss(pred, ob, mask), want, atol=1e-5)
    perm = torch.tensor([2, 0, 1])
    assert torch.allclose(set_loss(pred[:, perm], ob, mask), want, atol=1e-5)
    assert set_loss(ob, ob, torch.ones_like(mask)) < 1e-10  # a prediction on the set: 0


def test_a_set_fit_learns_obstacles_whose_label_order_is_random():
    """Two obstacles at x = u0 and x = u1 listed in a random order: no slot-wise map can follow
    the labels, the set loss does not care."""
    g = torch.Generator().manual_seed(0)
    u = torch.rand(600, 2, generator=g)
    ob = torch.zeros(600, 2, 3)
    ob[:, 0, 0], ob[:, 1, 0] = u[:, 0], u[:, 1]
    swap = torch.rand(600, generator=g) < 0.5
    ob[swap] = ob[swap].flip(1)
    mask = torch.ones(600, 2, dtype=torch.bool)
    train = torch.arange(600) < 500
    torch.manual_seed(0)
    trunk, x = mlp_trunk(u.double(), train)
    net = SetHead(trunk, 256, 2, ob[mask].mean(0), ob[mask].std(0).clamp_min(1e-3))
    pred = fit_set(net, lambda b: x[b], ob, mask, train, steps=600, lr=3e-3)
    miss, phantom = set_errors(pred, ob, mask)
    assert float(miss[~train].square().mean().sqrt()) < 0.05  # spread 0.29 per obstacle
    assert float(phantom[~train].square().mean().sqrt()) < 0.05


def test_compare_returns_every_map_per_obstacle_count():
    g = torch.Generator().manual_seed(0)
    n = 96
    pixels = torch.randint(0, 256, (n, 32, 32, 3), dtype=torch.uint8, generator=g)
    ob = torch.rand(n, 3, 3, generator=g)
    mask = torch.arange(3)[None] < torch.randint(1, 4, (n, 1), generator=g)
    z, feats = torch.randn(n, 4, generator=g).double(), torch.randn(n, 8, generator=g).double()
    held = torch.arange(n) % 5 == 0
    res = compare(z, feats, pixels, ob, mask, held, mlp_steps=5, cnn_epochs=2, image_size=32)
    assert list(res) == [
        "padded linear (z)",
        "set mlp (z)",
        "set mlp (encoder + z)",
        "set cnn (image)",
    ]
    counts = sorted(set(mask[held].sum(1).tolist()))
    for per in res.values():
        assert sorted(per) == counts
        assert sum(v[3] for v in per.values()) == int(held.sum())
        assert all(v[0] >= 0 and v[2] >= 0 for v in per.values())


def test_kept_scenes_keep_whole_scenes_of_the_given_rows():
    groups = torch.arange(200) // 10  # 20 scenes of 10 images
    rows = groups >= 4  # 16 scenes
    half = kept_scenes(groups, rows, 0.5)
    kept = torch.unique(groups[half])
    assert len(kept) == 8 and bool((kept >= 4).all())
    assert int(half.sum()) == 80  # whole scenes: every image of a kept scene
    assert torch.equal(kept_scenes(groups, rows, 1.0), rows)
    assert torch.equal(kept_scenes(groups, rows, 0.5), half)  # seeded
    assert len(torch.unique(groups[kept_scenes(groups, rows, 0.001)])) == 1


def test_compare_fits_on_the_given_rows_only():
    """A padded linear map fitted on rows whose labels are shifted by 1 m scores about 1 m off on
    the held-out rows; fitted on the unshifted rows, about 0."""
    g = torch.Generator().manual_seed(0)
    n = 400
    z = torch.randn(n, 4, generator=g).double()
    ob = torch.zeros(n, 3, 3)
    ob[:, 0] = z[:, :3].float() * 0.1
    mask = torch.zeros(n, 3, dtype=torch.bool)
    mask[:, 0] = True
    held = torch.arange(n) % 4 == 0
    shifted = torch.arange(n) % 4 == 1
    fit_ob = ob.clone()
    fit_ob[shifted, 0, 0] += 1.0
    pixels = torch.zeros(n, 32, 32, 3, dtype=torch.uint8)

    def miss_cm(train):
        res = compare(z, z, pixels, ob if train is None else fit_ob, mask, held, mlp_steps=0,
                      cnn_epochs=0, image_size=32, train=train)  # fmt: skip
        return res["padded linear (z)"][1][0]

    assert miss_cm(None) < 1.0  # cm: a linear map of z, fitted on exact labels
    assert miss_cm(shifted) > 90.0
    assert miss_cm(torch.arange(n) % 4 >= 2) < 1.0  # the shifted rows left out


@pytest.mark.parametrize("argv", [["--mlp-steps", "-1"], ["--cnn-epochs", "-2"]])
def test_bad_budgets_exit_2(argv, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path), *argv])
    assert e.value.code == 2
    assert argv[0] in capsys.readouterr().err


@pytest.mark.parametrize("frac", ["0", "1.5"])
def test_a_bad_train_fraction_exits_2(frac, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path), "--train-scenes", frac])
    assert e.value.code == 2
    assert "--train-scenes" in capsys.readouterr().err


def test_a_missing_vae_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path / "nope")])
    assert e.value.code == 2
    assert "nope" in capsys.readouterr().err
