"""The TorchRL double-DQN pieces against hand-written versions of the paper's update."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Categorical

from qdrl_torchrl.training.components import make_actor, make_loss, make_replay_buffer, make_target_updater
from qdrl_torchrl.training.schedule import epsilon_at

N_ACTIONS, N_FEATURES, GAMMA = 3, 4, 0.99


def tiny_actor(seed=0):
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(N_FEATURES, 8), torch.nn.Tanh(), torch.nn.Linear(8, N_ACTIONS))
    qnet = TensorDictModule(net, in_keys=["observation"], out_keys=["action_value"])
    return make_actor(qnet, Categorical(N_ACTIONS)), net


def batch(terminated, truncated, seed=1):
    g = torch.Generator().manual_seed(seed)
    n = len(terminated)
    terminated = torch.tensor(terminated).unsqueeze(-1)
    truncated = torch.tensor(truncated).unsqueeze(-1)
    return TensorDict({
        "observation": torch.randn(n, N_FEATURES, generator=g),
        "action": torch.randint(0, N_ACTIONS, (n,), generator=g),
        "next": {
            "observation": torch.randn(n, N_FEATURES, generator=g),
            "reward": torch.randn(n, 1, generator=g),
            "terminated": terminated,
            "truncated": truncated,
            "done": terminated | truncated,
        },
    }, batch_size=[n])


def hand_written_loss(online, target, td, huber=True):
    """y = r + gamma (1 - terminated) Q_target(s', argmax_a Q_online(s', a))."""
    with torch.no_grad():
        next_obs = td["next", "observation"]
        best = online(next_obs).argmax(-1, keepdim=True)
        next_q = target(next_obs).gather(-1, best).squeeze(-1)
        not_term = 1.0 - td["next", "terminated"].squeeze(-1).float()
        y = td["next", "reward"].squeeze(-1) + GAMMA * not_term * next_q
    q = online(td["observation"]).gather(-1, td["action"].unsqueeze(-1)).squeeze(-1)
    if huber:
        return torch.nn.functional.huber_loss(q, y, delta=1.0)
    return ((q - y) ** 2).mean()


def target_net_of(loss_module, online_net):
    """A copy of ``online_net`` holding the loss module's target parameters."""
    import copy

    target = copy.deepcopy(online_net)
    params = loss_module.target_value_network_params
    with torch.no_grad():
        for i, layer in ((0, target[0]), (2, target[2])):
            layer.weight.copy_(params["module", "0", "module", str(i), "weight"])
            layer.bias.copy_(params["module", "0", "module", str(i), "bias"])
    return target


def perturb_target(loss_module):
    with torch.no_grad():
        for p in loss_module.target_value_network_params.values(True, True):
            p.add_(0.3 * torch.randn_like(p))


@pytest.mark.parametrize("loss", ["huber", "l2"])
def test_double_dqn_loss_equals_hand_written_target(loss):
    actor, net = tiny_actor()
    loss_module = make_loss(actor, Categorical(N_ACTIONS), gamma=GAMMA, loss=loss)
    perturb_target(loss_module)  # online != target, so using the wrong one would show
    td = batch([False, True, False, False, True], [False, False, True, False, False])
    expected = hand_written_loss(net, target_net_of(loss_module, net), td, huber=loss == "huber")
    got = loss_module(td)["loss"]
    torch.testing.assert_close(got, expected, rtol=1e-6, atol=1e-7)
    # and the gradient flows into the online network only: the target's values enter the loss
    # (the hand-written target above) but its parameters get no gradient
    target_before = loss_module.target_value_network_params.clone()
    got.backward()
    assert net[0].weight.grad is not None and net[0].weight.grad.abs().sum() > 0
    target_params = list(loss_module.target_value_network_params.values(True, True))
    assert target_params and all(p.grad is None or not p.grad.any() for p in target_params)
    assert (loss_module.target_value_network_params == target_before).all()


def test_truncation_bootstraps_and_termination_does_not():
    actor, net = tiny_actor()
    loss_module = make_loss(actor, Categorical(N_ACTIONS), gamma=GAMMA)
    perturb_target(loss_module)
    target = target_net_of(loss_module, net)
    truncated = batch([False], [True])
    terminated = batch([True], [False])
    # truncated: the target includes gamma * Q_target(s', .); terminated: reward only
    for td, bootstraps in ((truncated, True), (terminated, False)):
        forced = {}
        for flag in (False, True):
            td_flag = td.clone()
            td_flag["next", "terminated"] = torch.full_like(td["next", "terminated"], flag)
            forced[flag] = hand_written_loss(net, target, td_flag)
        assert not torch.allclose(forced[False], forced[True])
        got = loss_module(td)["loss"]
        torch.testing.assert_close(got, forced[False] if bootstraps else forced[True])


def test_target_network_copies_exactly_every_100_optimizer_steps():
    actor, net = tiny_actor()
    loss_module = make_loss(actor, Categorical(N_ACTIONS), gamma=GAMMA)
    updater = make_target_updater(loss_module, 100)
    copies = []
    for step in range(1, 351):
        with torch.no_grad():
            net[2].bias.add_(1.0)  # the online net changes at every optimizer step
        updater.step()
        tgt = loss_module.target_value_network_params["module", "0", "module", "2", "bias"]
        if torch.equal(tgt, net[2].bias):
            copies.append(step)
    assert copies == [100, 200, 300]


@pytest.mark.parametrize("every", [1, 10])
def test_target_update_other_periods(every):
    actor, net = tiny_actor()
    loss_module = make_loss(actor, Categorical(N_ACTIONS), gamma=GAMMA)
    updater = make_target_updater(loss_module, every)
    copies = []
    for step in range(1, 31):
        with torch.no_grad():
            net[2].bias.add_(1.0)
        updater.step()
        if torch.equal(loss_module.target_value_network_params["module", "0", "module", "2", "bias"], net[2].bias):
            copies.append(step)
    assert copies == list(range(every, 31, every))


def test_epsilon_schedule_multiplies_every_250_down_to_the_floor():
    kw = dict(start=1.0, minimum=0.1, factor=0.99, every=250)
    assert epsilon_at(0, **kw) == 1.0
    assert epsilon_at(249, **kw) == 1.0
    assert epsilon_at(250, **kw) == pytest.approx(0.99)
    assert epsilon_at(749, **kw) == pytest.approx(0.99**2)
    assert epsilon_at(750, **kw) == pytest.approx(0.99**3)
    # 0.99**k reaches 0.1 at k = ceil(log(0.1)/log(0.99)) = 230 decays, i.e. iteration 57,500
    assert epsilon_at(229 * 250, **kw) > 0.1
    assert epsilon_at(230 * 250, **kw) == 0.1
    assert epsilon_at(100_000, **kw) == 0.1


def test_replay_buffer_samples_uniformly_from_what_was_stored():
    rb = make_replay_buffer(capacity=50, batch_size=64)
    rb.extend(TensorDict({"x": torch.arange(100)}, batch_size=[100]))
    assert len(rb) == 50  # capacity respected, oldest overwritten
    torch.manual_seed(0)
    seen = torch.cat([rb.sample()["x"] for _ in range(200)])
    assert seen.min() >= 50 and seen.max() <= 99
    counts = torch.bincount(seen - 50, minlength=50).float()
    assert counts.min() > 0.5 * counts.mean() and counts.max() < 1.5 * counts.mean()


@pytest.mark.parametrize("kind", ["uniform", "prioritized"])
@pytest.mark.parametrize("n_frames", [1, 499, 1200])
def test_the_chunked_warm_up_stores_what_one_extend_per_step_stores(kind, n_frames):
    from qdrl_torchrl.training.single import WARM_UP_CHUNK, StopRequest, random_warm_up

    assert n_frames == 1 or n_frames % WARM_UP_CHUNK  # a short last chunk (1200: 500, 500, 200)
    steps = [batch([False], [i % 7 == 6], seed=i) for i in range(n_frames)]
    one_by_one = make_replay_buffer(2000, 64, kind=kind)
    for step in steps:
        one_by_one.extend(step)
    chunked = make_replay_buffer(2000, 64, kind=kind)
    updates = []
    random_warm_up(iter(steps), chunked, n_frames, type("Bar", (), {"update": lambda self, n: updates.append(n)})(),
                   StopRequest())
    assert len(chunked) == len(one_by_one) == n_frames and len(updates) == n_frames
    assert (chunked[:n_frames] == one_by_one[:n_frames]).all()
    if kind == "prioritized":  # every new transition at the highest priority so far, as one by one
        idx = torch.arange(n_frames)
        assert torch.equal(chunked.sampler._sum_tree[idx], one_by_one.sampler._sum_tree[idx])
    a, b = (_seeded_sample(buffer) for buffer in (one_by_one, chunked))
    assert (a.exclude("index", "priority_weight") == b.exclude("index", "priority_weight")).all()


def _seeded_sample(buffer):
    """A sample drawn after seeding torch and numpy (TorchRL's prioritized sampler draws from numpy)."""
    import numpy as np

    torch.manual_seed(5)
    np.random.seed(5)
    return buffer.sample()
