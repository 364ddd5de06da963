"""rmpl.studies.readout_slots: distances between readout slots and present obstacles."""

import torch

from rmpl.studies.readout_slots import count_accuracy
from rmpl.vision.readout import padded_labels
from rmpl.vision.set_perception import slot_distances


def test_slot_distances_find_phantoms_and_unseen_obstacles():
    ob = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [9.0, 9.0, 9.0]]])
    mask = torch.tensor([[True, True, False]])  # the third slot's position is not an obstacle
    pred = torch.tensor([[[0.0, 0.1, 0.0], [0.9, 0.0, 0.0], [9.0, 9.0, 9.0]]])
    slot, real = slot_distances(pred, ob, mask)
    # slot 2 sits on the absent obstacle's position: its nearest present one is far (a phantom)
    assert torch.allclose(slot[0, :2], torch.tensor([0.1, 0.1]))
    assert slot[0, 2] > 10
    assert torch.allclose(real[0, :2], torch.tensor([0.1, 0.1])) and torch.isinf(real[0, 2])


def test_padded_labels_copy_present_obstacles():
    ob = torch.arange(9.0).view(1, 3, 3).repeat(2, 1, 1)
    mask = torch.tensor([[True, False, False], [True, True, False]])
    rep, ordered = padded_labels(ob, mask, "repeat"), padded_labels(ob, mask, "ordered")
    assert torch.equal(rep[0], ob[0, [0, 0, 0]]) and torch.equal(ordered[0], ob[0, [0, 0, 0]])
    assert torch.equal(rep[1], ob[1, [0, 1, 0]]) and torch.equal(ordered[1], ob[1, [0, 0, 1]])


def test_count_accuracy_is_high_when_separable_and_chance_when_not():
    g = torch.Generator().manual_seed(0)
    n = torch.randint(1, 4, (600,), generator=g)
    train = torch.arange(600) < 450
    separable = torch.nn.functional.one_hot(n - 1, 3).double() * 3 + 0.1 * torch.randn(
        600, 3, generator=g
    )
    noise = torch.randn(600, 3, generator=g).double()
    assert count_accuracy(separable, n, train) > 0.95
    assert count_accuracy(noise, n, train) < 0.5
