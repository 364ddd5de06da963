"""rmpl.studies.bc_inputs: the columns it reads out of a real run's replay, and its fits."""

import pytest
import torch
import yaml
from smoke import compose_cfg, tiny_run

from rmpl.studies.bc_inputs import actor_latent_columns, column_slices, main, study
from rmpl.train import train


def test_column_slices_follow_catTensors_order():
    from tensordict import TensorDict
    from torchrl.envs.transforms import CatTensors

    dims = {"q": 7, "ee_pos": 3, "z": 4, "goal_hat": 3}
    td = TensorDict({k: torch.randn(2, d) for k, d in dims.items()}, [2])
    cat = CatTensors(in_keys=list(dims), out_key="observation", del_keys=False)(td)["observation"]
    for key, cols in column_slices(dims).items():
        assert torch.equal(cat[:, cols], td[key])
    cfg = {"obs": {"kind": "vision", "readout": True}, "vision": {"latent_dim": 16},
           "env": {"num_obstacles": 1}}  # fmt: skip
    assert actor_latent_columns(cfg) == slice(32, 48)  # 20 proprio + 12 readout columns first
    assert actor_latent_columns({"obs": {"kind": "state"}}) is None


def test_episodes_end_at_the_last_n_step_transition():
    from rmpl.studies.bc_inputs import episode_index

    # two episodes of 4 and 2 steps with 3-step returns: the last 3 (all 2) reach the end
    done = torch.tensor([0, 1, 1, 1, 1, 1], dtype=torch.bool)
    steps = torch.tensor([3, 3, 2, 1, 2, 1])
    assert episode_index(done, steps).tolist() == [0, 0, 0, 0, 1, 1]
    one_step = torch.tensor([0, 0, 1, 0, 1], dtype=torch.bool)
    assert episode_index(one_step, torch.ones(5, dtype=torch.long)).tolist() == [0, 0, 0, 1, 1]


def test_a_state_runs_exact_inputs_are_its_actors_positions(tmp_path, capsys):
    """On a positions-only state run (no noise) the actor's observation holds the exact goal
    and obstacle positions: the study's "exact" columns, read from the critic's state, must be
    the same numbers; the fits report errors for every input."""
    cfg = compose_cfg(*tiny_run(160), "obs.obstacle_features=position", "obs.critic=privileged",
                      experiment="rpl_single_state")  # fmt: skip
    train(cfg, tmp_path)
    res = study(tmp_path, updates=50)
    assert set(res["fits"]) == {"actor input", "exact, no z"}
    assert res["transitions"] > 100 and res["episodes"] >= 2
    for r in res["fits"].values():
        assert 0 < r["train_mse"] and 0 < r["held_mse"] and r["held_r2"] <= 1
    from rmpl.studies.bc_inputs import input_sets, load_replay

    data = load_replay(tmp_path, yaml.safe_load((tmp_path / "config.yaml").read_text()))
    exact = input_sets(data, None)["exact, no z"]
    obs = data["observation"]  # ee_pos, ee_vel, goal_pos, goal_rel, slots (active, p, ...), ...
    assert torch.equal(exact[:, :12], obs[:, :12])
    assert torch.equal(exact[:, 12:15], obs[:, 13:16])  # the first slot's position
    assert torch.equal(exact[:, 15:18], obs[:, 42:45])  # its offset from the hand
    assert torch.equal(exact[:, 18:], obs[:, 51:])  # q, qd
    main([str(tmp_path), "--updates", "20"])
    assert "held R2" in capsys.readouterr().out


def test_a_run_without_its_replay_is_one_line_exit_2(tmp_path, capsys):
    (tmp_path / "config.yaml").write_text("obs: {kind: state}\n")
    for args in ([str(tmp_path)], [str(tmp_path / "missing")], [str(tmp_path), "--updates", "0"]):
        with pytest.raises(SystemExit) as e:
            main(args)
        err = capsys.readouterr().err
        assert e.value.code == 2 and err.count("\n") == 1 and err.startswith("error: ")


def test_a_replay_without_teacher_labels_is_a_clear_error(tmp_path):
    cfg = compose_cfg(*tiny_run(160), "obs.obstacle_features=position", "obs.critic=privileged",
                      experiment="rpl_single_paper_state")  # fmt: skip
    train(cfg, tmp_path)
    with pytest.raises(ValueError, match="carries a teacher label"):
        study(tmp_path, updates=10)
