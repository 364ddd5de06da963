"""Policy observations (rmpl.obs) from typed settings (rmpl.settings.ObsSettings)."""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rmpl.env import TaskConfig
from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES
from rmpl.errors import UsageError
from rmpl.perception.slots import repeat_padding
from rmpl.settings import ObsSettings
from rmpl.stack import make_stack


def _state(**kw):
    return ObsSettings(kind="state", relative=True, **kw)


def _slots(*rows):
    """(M*F,) from up to M slot rows [active, px, py, pz, hx, hy, hz, onehot(3)]."""
    ob = torch.zeros(MAX_OBSTACLES, OBSTACLE_FEATURES)
    for i, r in enumerate(rows):
        if r is not None:
            ob[i] = torch.tensor(r, dtype=torch.float32)
    return ob.flatten()


A = [1, 0.5, 0.1, 0.3, 0.04, 0.04, 0.04, 1, 0, 0]
B = [1, 0.4, -0.2, 0.4, 0.05, 0.05, 0.05, 0, 1, 0]


def test_repeat_padding_fills_empty_slots_with_present_ones():
    view = lambda t: repeat_padding(t).view(MAX_OBSTACLES, OBSTACLE_FEATURES)  # noqa: E731
    a, b = torch.tensor(A), torch.tensor(B)
    out = view(_slots(A))
    assert torch.equal(out, torch.stack([a, a, a]))
    out = view(_slots(A, B))
    assert torch.equal(out, torch.stack([a, b, a]))  # cycles through the present slots
    out = view(_slots(None, B))
    assert torch.equal(out, torch.stack([b, b, b]))
    full = _slots(A, B, A)
    assert torch.equal(repeat_padding(full), full)  # nothing to pad: unchanged
    empty = _slots()
    assert torch.equal(repeat_padding(empty), empty)  # no obstacle: unchanged
    batch = torch.stack([_slots(A), _slots(A, B), empty])  # batch dims
    assert torch.equal(repeat_padding(batch)[1], repeat_padding(_slots(A, B)))


def test_padded_observation_on_the_real_env_leaves_the_env_state_alone():
    task = TaskConfig(num_obstacles=1, pixels=False)
    env = make_stack(task, rmp={"baseline": True}, obs=_state(obstacle_padding="repeat"), seed=3)
    check_env_specs(env)
    td = env.reset()
    raw = td["obstacles"].view(MAX_OBSTACLES, OBSTACLE_FEATURES)
    assert int((raw[:, 0] > 0.5).sum()) == 1  # the env (and the teacher) see one obstacle
    padded = td["obstacles_padded"].view(MAX_OBSTACLES, OBSTACLE_FEATURES)
    assert bool((padded[:, 0] > 0.5).all()) and torch.equal(padded[1], padded[0])
    # the policy's observation carries the padded slots, and the relative vectors follow them
    plain = make_stack(task, rmp={"baseline": True}, obs=_state(), seed=3)
    td0 = plain.reset()
    assert td["observation"].shape == td0["observation"].shape
    rel = td["obstacles_rel"].view(MAX_OBSTACLES, 3)
    assert torch.allclose(rel[2], padded[0, 1:4] - td["ee_pos"])
    assert not torch.equal(td["observation"], td0["observation"])


def test_unknown_padding_is_a_usage_error():
    with pytest.raises(UsageError, match="obs.obstacle_padding"):
        _state(obstacle_padding="mean")


def test_privileged_critic_observation_is_the_state_observation_of_the_same_step():
    """obs.critic=privileged (vision): ``critic_observation`` equals what an ``obs=state`` stack on
    the same seed calls ``observation``, step by step; the actor's ``observation`` is unchanged."""
    from rmpl.vision.vae import BetaVAE

    torch.manual_seed(0)
    vae = BetaVAE(64, 4).eval()
    kw = dict(rmp={"baseline": True}, seed=5)
    image = ObsSettings(kind="vision")
    asym = make_stack(TaskConfig(num_obstacles=2), obs=ObsSettings(kind="vision", critic="privileged"),
                      vae=vae, **kw)  # fmt: skip
    same = make_stack(TaskConfig(num_obstacles=2), obs=image, vae=vae, **kw)
    state = make_stack(TaskConfig(num_obstacles=2, pixels=False), obs=_state(), **kw)
    assert "critic_observation" not in same.observation_spec.keys()
    assert asym.observation_spec["critic_observation"] == state.observation_spec["observation"]
    ta, ts, t0 = asym.reset(), state.reset(), same.reset()
    g = torch.Generator().manual_seed(1)
    for _ in range(4):
        torch.testing.assert_close(ta["critic_observation"], ts["observation"])
        torch.testing.assert_close(ta["observation"], t0["observation"])
        act = torch.rand(7, generator=g) * 2 - 1
        ta = asym.step(ta.set("action", act))["next"]
        ts = state.step(ts.set("action", act))["next"]
        t0 = same.step(t0.set("action", act))["next"]
    check_env_specs(asym)  # after the comparison: it draws scenes from the env's RNG
    with pytest.raises(UsageError, match="obs.critic"):
        ObsSettings(kind="vision", critic="oracle")


def test_positions_only_hides_size_and_shape_from_the_actor_and_not_from_the_critic():
    """obs.obstacle_features=position: the actor's observation is the full one with every
    slot's half extents and shape one-hot at 0; critic=privileged keeps the full state."""
    task = TaskConfig(num_obstacles=2, pixels=False)
    kw = dict(rmp={"baseline": True}, seed=4)
    full = make_stack(task, obs=_state(), **kw)
    pos = make_stack(task, obs=_state(obstacle_features="position", critic="privileged"), **kw)
    tf, tp = full.reset(), pos.reset()
    assert tp["observation"].shape == tf["observation"].shape
    assert torch.equal(tp["critic_observation"], tf["observation"])
    slots = tp["obstacles_pos_only"].view(MAX_OBSTACLES, OBSTACLE_FEATURES)
    raw = tf["obstacles"].view(MAX_OBSTACLES, OBSTACLE_FEATURES)
    assert torch.equal(slots[:, :4], raw[:, :4]) and not slots[:, 4:].any()
    assert raw[:2, 4:].any()  # there was something to hide
    # the observation differs exactly by the hidden entries (the two obstacles' 6 each)
    diff = (tp["observation"] != tf["observation"]).sum().item()
    assert diff == int((raw[:, 4:] != 0).sum())
    assert torch.equal(tp["obstacles_rel"], tf["obstacles_rel"])  # positions are kept
    check_env_specs(pos)  # after the comparison: it draws scenes from the env's RNG
    # without privileged, the critic reads the actor's observation (no critic key)
    assert (
        "critic_observation"
        not in make_stack(
            task, obs=_state(obstacle_features="position"), **kw
        ).observation_spec.keys()
    )
    with pytest.raises(
        UsageError, match="obs.obstacle_features=.size.; allowed: full, position, clearance"
    ):
        _state(obstacle_features="size")
    with pytest.raises(UsageError, match="obs.obstacle_features=position needs obs.kind=state"):
        ObsSettings(kind="vision", obstacle_features="position")


def test_a_state_run_with_positions_only_trains_its_critic_on_the_whole_state(tmp_path):
    from smoke import compose_cfg, tiny_run

    from rmpl.train import Trainer

    cfg = compose_cfg(*tiny_run(30), "obs.obstacle_features=position", "obs.critic=privileged",
                      experiment="rpl_single", recipe="teacher")  # fmt: skip
    tr = Trainer(cfg, tmp_path)
    assert tr.critic_key == "critic_observation"
    td = tr.env.reset()
    assert not td["observation"].equal(td["critic_observation"])  # the actor lacks the sizes


def _box_surface(c, h, n=41):
    """Points on the faces of the box (c, h): an n x n grid on each of the 6 faces."""
    u = np.linspace(-1.0, 1.0, n)
    a, b = np.meshgrid(u, u)
    pts = []
    for axis in range(3):
        o = [i for i in range(3) if i != axis]
        for side in (-1.0, 1.0):
            p = np.zeros((n * n, 3))
            p[:, axis] = side
            p[:, o[0]], p[:, o[1]] = a.ravel(), b.ravel()
            pts.append(c + p * h)
    return np.concatenate(pts)


def test_clearance_is_a_set_function_of_the_obstacles_and_matches_brute_force_distances():
    """obs.obstacle_features=clearance: the same vector for any order or repetition of the
    obstacles, c_max and zero normals with none, and per group the smallest sphere-to-surface
    distance, checked against points sampled on the obstacles' surfaces."""
    from rmpl.obs import ClearanceFeatures
    from rmpl.rmp.collision import ControlPoints

    clr = ClearanceFeatures(c_max=0.5)
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    p = ControlPoints().positions(q)
    tcp = p[-1]  # a finger sphere: put obstacles near the hand so that the cap does not bind
    box = [1, *(tcp + [0.12, 0.0, -0.05]), 0.05, 0.04, 0.06, 1, 0, 0]
    ball = [1, *(tcp + [-0.05, 0.14, 0.0]), 0.045, 0.045, 0.045, 0, 1, 0]
    f = lambda *rows: clr.features(q, _slots(*rows).double().numpy())  # noqa: E731
    one = f(box)
    assert np.allclose(f(box, box, box), one) and np.allclose(f(None, box), one)
    two = f(box, ball)
    assert np.allclose(f(ball, box), two) and np.allclose(f(ball, box, ball), two)
    assert not np.allclose(one, two)  # the ball is closer to some group than the box
    none = f().reshape(-1, 4)
    assert np.allclose(none[:, 0], 0.5) and not none[:, 1:].any()
    # brute force: per group, min over its spheres and the sampled surfaces of |p - s| - r
    surf = {
        "box": _box_surface(np.array(box[1:4]), np.array(box[4:7])),
        "ball": np.array(ball[1:4]) + 0.045 * _unit_sphere(4000),
    }
    r = ControlPoints().radius
    for i, g in enumerate(clr.groups):
        d = min(
            (np.linalg.norm(p[g][:, None] - s[None], axis=-1) - r[g][:, None]).min()
            for s in surf.values()
        )
        c = two.reshape(-1, 4)[i]
        if d < 0.5:
            assert abs(c[0] - d) < 3e-3, (i, c[0], d)
            assert abs(np.linalg.norm(c[1:]) - 1.0) < 1e-6
        else:
            assert c[0] == 0.5


def _unit_sphere(n):
    v = np.random.default_rng(0).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_clearance_observation_is_the_same_under_either_padding():
    """The actor's clearance observation does not depend on how empty slots are padded (it reads
    the set); the privileged critic keeps the full, padded state."""
    task = TaskConfig(num_obstacles=1, pixels=False)
    kw = dict(rmp={"baseline": True}, seed=3)
    clr = dict(obstacle_features="clearance", critic="privileged")
    zeros = make_stack(task, obs=_state(**clr), **kw)
    rep = make_stack(task, obs=_state(obstacle_padding="repeat", **clr), **kw)
    tz, tr = zeros.reset(), rep.reset()
    assert tz["observation"].shape == (20 + 3 + 24 + 3,)
    assert torch.equal(tz["observation"], tr["observation"])
    assert not torch.equal(tz["critic_observation"], tr["critic_observation"])
    act = torch.zeros(7)
    for _ in range(3):
        tz = zeros.step(tz.set("action", act))["next"]
        tr = rep.step(tr.set("action", act))["next"]
        assert torch.equal(tz["observation"], tr["observation"])
    check_env_specs(rep)
    with pytest.raises(UsageError, match="clearance with obs.kind=vision needs obs.readout=true"):
        ObsSettings(kind="vision", obstacle_features="clearance")
    with pytest.raises(UsageError, match="does not carry obs.obstacle_velocity"):
        _state(obstacle_velocity=True, obstacle_features="clearance")
