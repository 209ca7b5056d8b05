"""Finite shots, parameter-shift gradients and execution accounting (models/shots.py,
models/statevector.py), against the exact simulator and autograd."""

from __future__ import annotations

import dataclasses
import math
import random
import zlib

import pytest
import torch
from tensordict.nn import InteractionType, set_interaction_type

from qdrl_torchrl.models import CircuitSpec, ReuploadingPQC, circuit_names, get_circuit, make_qnet
from qdrl_torchrl.models.shots import (
    ReadoutSampler,
    ShotPQC,
    attach_counter,
    encoding_angles,
    execution_counts,
    parameter_shift_gradients,
    sample_counts,
    trainable_rotations,
)
from qdrl_torchrl.models.simulator.common import readout_matrix
from qdrl_torchrl.models.statevector import layer_angles, simulate


def random_spec(seed: int, n_qubits: int, n_layers: int = 2, n_features: int = 3) -> CircuitSpec:
    """Random axes per qubit, per-layer feature tables, CZ/CNOT/SWAP gates, product readouts."""
    rng = random.Random(seed)
    n_enc = rng.randint(1, 3)
    enc = tuple("".join(rng.choice("xyz") for _ in range(n_enc)) for _ in range(n_qubits))
    table = [[[rng.randrange(n_features) for _ in range(n_enc)] for _ in range(n_qubits)] for _ in range(n_layers)]
    gates = [(rng.choice(("cz", "cnot", "swap")), *rng.sample(range(n_qubits), 2)) for _ in range(rng.randint(0, 4))]
    readout = [tuple(sorted(rng.sample(range(n_qubits), rng.randint(1, 2)))) for _ in range(3)]
    return CircuitSpec(n_qubits=n_qubits, n_layers=n_layers, n_features=n_features, encoding_axes=enc,
                       feature_table=table, variational_axes="".join(rng.choice("xyz") for _ in range(rng.randint(1, 3))),
                       entangler=gates, readout=readout, initial_block=rng.random() < 0.7,
                       activation=rng.choice(("atan", "identity")))


def double(net):
    net = net.double()
    with torch.no_grad():  # input scales away from 1, so that their gradients are generic
        net.input_scale.uniform_(0.5, 1.5)
    return net


SPECS = [get_circuit(name, n_qubits=3, n_layers=3, n_features=3, n_actions=3) for name in circuit_names()] + [
    random_spec(seed, q) for seed, q in ((1, 3), (2, 4), (3, 2))]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: f"{s.name}-{s.n_qubits}q-{zlib.crc32(repr(s).encode()) % 1000}")
def test_statevector_simulator_matches_exact_simulator_with_per_circuit_angles(spec):
    torch.manual_seed(0)
    nets = [double(ReuploadingPQC(spec)) for _ in range(3)]  # three circuits, three parameter sets
    x = torch.randn(3, spec.n_features, dtype=torch.float64)
    theta = torch.stack([n.theta for n in nets])
    phi = torch.cat([encoding_angles(spec, n.input_scale, x[i:i + 1]) for i, n in enumerate(nets)])
    psi = simulate(spec, layer_angles(spec, theta, phi))
    ours = (psi.abs() ** 2) @ readout_matrix(spec.readout, spec.n_qubits)
    exact = torch.cat([n.expectations(x[i:i + 1]) for i, n in enumerate(nets)])
    torch.testing.assert_close(ours, exact.detach(), rtol=0, atol=1e-12)


@pytest.mark.parametrize("suffix_matrices", [True, False])
def test_generator_states_give_the_explicitly_shifted_circuits(suffix_matrices):
    """E(a_g +- pi/2) of every rotation from the generator states = the shifted circuits run one
    by one (per-circuit angles), exactly."""
    spec = random_spec(7, 3)
    torch.manual_seed(1)
    net = double(ReuploadingPQC(spec))
    x = torch.randn(2, spec.n_features, dtype=torch.float64)
    theta, phi = net.theta.detach(), encoding_angles(spec, net.input_scale, x).detach()
    obs = readout_matrix(spec.readout, spec.n_qubits)
    w = torch.randn(2, spec.n_actions, dtype=torch.float64)
    grad_theta, grad_phi = parameter_shift_gradients(spec, theta, phi, w, shots=None, suffix_matrices=suffix_matrices)

    def shifted(which, index, sign):
        t, p = theta.expand(2, *theta.shape).clone(), phi.clone()
        (t if which == "theta" else p)[(slice(None), *index)] += sign * math.pi / 2
        return (simulate(spec, layer_angles(spec, t, p)).abs() ** 2) @ obs  # (2, A)

    for index in [tuple(i) for i in torch.cartesian_prod(*map(torch.arange, theta.shape)).tolist()]:
        d = (shifted("theta", index, 1) - shifted("theta", index, -1)) / 2
        assert abs(float((d * w).sum()) - float(grad_theta[index])) < 1e-12
    for index in [tuple(i) for i in torch.cartesian_prod(*map(torch.arange, phi.shape[1:])).tolist()]:
        d = (shifted("phi", index, 1) - shifted("phi", index, -1)) / 2
        torch.testing.assert_close((d * w).sum(-1), grad_phi[(slice(None), *index)], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", circuit_names())
def test_parameter_shift_with_exact_values_equals_autograd_for_every_preset(name):
    spec = get_circuit(name, n_qubits=3, n_layers=4, n_features=3, n_actions=3)
    torch.manual_seed(2)
    ref = double(ReuploadingPQC(spec))
    net = ShotPQC(spec, shots=None, gradient="parameter_shift").double()
    net.load_state_dict(ref.state_dict())
    x = torch.randn(5, 3, dtype=torch.float64)
    xr, xn = x.clone().requires_grad_(), x.clone().requires_grad_()
    w = torch.randn(5, 3, dtype=torch.float64)
    (ref(xr) * w).sum().backward()
    (net(xn) * w).sum().backward()
    for p in ("theta", "input_scale", "output_scale"):
        torch.testing.assert_close(getattr(net, p).grad, getattr(ref, p).grad, rtol=0, atol=1e-12)
    torch.testing.assert_close(xn.grad, xr.grad, rtol=0, atol=1e-12)


def test_parameter_shift_equals_autograd_on_seven_qubits_gate_by_gate():
    """Above 6 qubits the generator states are carried gate by gate (grouped Kronecker layers)."""
    spec = get_circuit("pqc3", n_qubits=7, n_layers=2, n_features=3, n_actions=3)
    torch.manual_seed(3)
    ref = double(ReuploadingPQC(spec))
    net = ShotPQC(spec, shots=None, gradient="parameter_shift").double()
    net.load_state_dict(ref.state_dict())
    x = torch.randn(2, 3, dtype=torch.float64)
    (ref(x) ** 2).sum().backward()
    (net(x) ** 2).sum().backward()
    torch.testing.assert_close(net.theta.grad, ref.theta.grad, rtol=0, atol=1e-12)
    torch.testing.assert_close(net.input_scale.grad, ref.input_scale.grad, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------------------------
# sampling


def test_sample_counts_are_multinomial():
    g = torch.Generator().manual_seed(4)
    p = torch.tensor([0.5, 0.3, 0.15, 0.05, 0.0], dtype=torch.float64)
    n, reps = 50, 4000
    counts = sample_counts(p.expand(reps, 5), n, g)
    assert torch.all(counts.sum(-1) == n) and torch.all(counts[:, -1] == 0)
    se = torch.sqrt(n * p * (1 - p) / reps)
    assert torch.all((counts.mean(0) - n * p).abs() <= 3 * se + 1e-12)


def test_marginal_from_subset_expectations_is_the_state_marginal():
    spec = dataclasses.replace(random_spec(5, 4), readout=((0, 2), (3,), (2, 3)))
    torch.manual_seed(5)
    net = double(ReuploadingPQC(spec))
    sampler = ReadoutSampler(spec)
    x = torch.randn(3, spec.n_features, dtype=torch.float64)
    phi = encoding_angles(spec, net.input_scale, x)
    probs = simulate(spec, layer_angles(spec, net.theta.expand(3, *net.theta.shape), phi)).abs() ** 2
    sub = double(ReuploadingPQC(dataclasses.replace(spec, readout=sampler.subsets)))
    sub.load_state_dict({**net.state_dict(), "output_scale": torch.ones(len(sampler.subsets))})
    torch.testing.assert_close(sampler.marginal_from_subsets(sub.expectations(x)).detach(),
                               (probs @ sampler.marginal).detach(), rtol=0, atol=1e-12)


def test_every_readout_is_estimated_from_the_same_bitstrings():
    """With one shot every readout is one bitstring's value: <Z0 Z1> = <Z0><Z1> and two readouts
    of the same qubit agree, on every draw."""
    spec = dataclasses.replace(get_circuit("pqc3", n_layers=2, n_features=3, n_actions=3),
                               readout=((0,), (1,), (0, 1), (0,)))
    net = ShotPQC(spec, shots=1, generator=torch.Generator().manual_seed(6))
    with torch.no_grad():
        e = net(torch.randn(200, 3))
    assert set(e.unique().tolist()) <= {-1.0, 1.0}
    assert torch.equal(e[:, 2], e[:, 0] * e[:, 1]) and torch.equal(e[:, 3], e[:, 0])


def _estimates(net, x, reps):
    with torch.no_grad():
        return net(x.expand(reps, -1))  # every row its own execution


def test_shot_values_are_unbiased_and_their_spread_scales_as_one_over_sqrt_n():
    spec = get_circuit("pqc3", n_layers=3, n_features=3, n_actions=3)
    torch.manual_seed(7)
    ref = double(ReuploadingPQC(spec))
    x = torch.randn(1, 3, dtype=torch.float64)
    exact = ref.expectations(x).detach()[0]
    reps, stds = 4000, []
    for n in (100, 400):
        net = ShotPQC(spec, shots=n, generator=torch.Generator().manual_seed(n)).double()
        net.load_state_dict(ref.state_dict())
        e = _estimates(net, x, reps)
        assert torch.all((e.mean(0) - exact).abs() <= 3 * e.std(0) / math.sqrt(reps))
        torch.testing.assert_close(e.var(0), (1 - exact**2) / n, rtol=0.1, atol=0)  # binomial variance
        stds.append(e.std(0))
    # a sample std of R draws has relative standard error ~ 1/sqrt(2(R-1)); the ratio of two: x sqrt(2)
    tol = 4 * math.sqrt(2) / math.sqrt(2 * (reps - 1))
    assert torch.all((stds[0] / stds[1] / 2 - 1).abs() < tol)


def test_parameter_shift_estimates_are_unbiased_and_spread_as_one_over_sqrt_n():
    """Encoding-angle derivatives: one estimate per row of a 2,000-row batch (each row its own
    shifted circuits and shots); theta: the module's backward, repeated."""
    spec = get_circuit("pqc3", n_layers=1, n_features=3, n_actions=3)
    torch.manual_seed(8)
    ref = double(ReuploadingPQC(spec))
    x = torch.randn(1, 3, dtype=torch.float64)
    w = torch.tensor([[0.7, -1.1, 0.4]], dtype=torch.float64)
    phi = encoding_angles(spec, ref.input_scale, x).detach()
    exact_theta, exact_phi = parameter_shift_gradients(spec, ref.theta, phi, w, shots=None)
    rows, stds = 2000, []
    for n in (50, 200):
        g = torch.Generator().manual_seed(n)
        _, d = parameter_shift_gradients(spec, ref.theta, phi.expand(rows, *phi.shape[1:]), w.expand(rows, 3),
                                         shots=n, generator=g)
        d = d.flatten(1)
        se = d.std(0) / math.sqrt(rows)
        assert torch.all((d.mean(0) - exact_phi.flatten()).abs() <= 3 * se)
        stds.append(d.std(0))
    # a sample std of R draws has relative standard error ~ 1/sqrt(2(R-1)); the ratio of two: x sqrt(2)
    tol = 4 * math.sqrt(2) / math.sqrt(2 * (rows - 1))
    assert torch.all((stds[0] / stds[1] / 2 - 1).abs() < tol)

    net = ShotPQC(spec, shots=50, gradient="parameter_shift", generator=torch.Generator().manual_seed(9)).double()
    net.load_state_dict(ref.state_dict())
    reps, draws = 60, []
    for _ in range(reps):
        net.zero_grad()
        (net(x) * w).sum().backward()
        draws.append(net.theta.grad.flatten().clone())
    d = torch.stack(draws)
    assert torch.all((d.mean(0) - exact_theta.flatten()).abs() <= 3 * d.std(0) / math.sqrt(reps))


def test_exact_gradient_with_shots_is_autograd_of_the_exact_values():
    spec = get_circuit("pqc1", n_layers=3, n_features=3, n_actions=3)
    torch.manual_seed(9)
    ref = double(ReuploadingPQC(spec))
    net = ShotPQC(spec, shots=100, gradient="exact").double()
    net.load_state_dict(ref.state_dict())
    x = torch.randn(4, 3, dtype=torch.float64)
    w = torch.randn(4, 3, dtype=torch.float64)
    q = net(x)
    assert torch.allclose(q * 100, (q * 100).round(), atol=1e-9)  # multiples of 1/N (output_scale 1)
    (q * w).sum().backward()
    (ref(x) * w).sum().backward()
    torch.testing.assert_close(net.theta.grad, ref.theta.grad, rtol=0, atol=1e-12)


def test_shot_module_is_a_drop_in_replacement():
    spec = get_circuit("pqc3", n_layers=2, n_features=3, n_actions=3)
    ref, net = ReuploadingPQC(spec), ShotPQC(spec, shots=10)
    assert net.state_dict().keys() == ref.state_dict().keys()
    assert [n for n, _ in net.named_parameters()] == [n for n, _ in ref.named_parameters()]
    assert net(torch.randn(2, 5, 3)).shape == (2, 5, 3)
    with pytest.raises(ValueError, match="shots: expected"):
        ShotPQC(spec, shots=0)
    with pytest.raises(ValueError, match="gradient: expected"):
        ShotPQC(spec, gradient="adjoint")


# --------------------------------------------------------------------------------------------
# factory and accounting


def test_factory_default_is_todays_module_and_options_pick_the_new_ones():
    module, _ = make_qnet("pqc3", 3, 3, layers=2)
    assert type(module.module) is ReuploadingPQC
    module, _ = make_qnet("pqc3", 3, 3, layers=2, shots=100, gradient="parameter_shift")
    assert type(module.module) is ShotPQC and module.module.shots == 100
    with pytest.raises(ValueError, match="backend: expected 'fast'"):
        make_qnet("pqc3", 3, 3, layers=2, shots=100, backend="pennylane")


def test_execution_counts_by_phase():
    spec = get_circuit("pqc3", n_layers=2, n_features=3, n_actions=3)
    rotations = 3 * 3 * 3 + 2 * 3 * 3  # theta (3, 3, 3) and 18 encoding gates
    for gradient in ("exact", "parameter_shift"):
        net = ShotPQC(spec, shots=10, gradient=gradient)
        attach_counter(net)
        assert trainable_rotations(net) == rotations
        with torch.no_grad():
            net(torch.rand(3))  # acting: one state
            with set_interaction_type(InteractionType.DETERMINISTIC):
                net(torch.rand(4, 3))  # evaluation
        net(observation=torch.rand(5, 3)).sum().backward()  # a gradient-bearing learning forward
        c = execution_counts(net)
        shifted = 2 * rotations * 5
        assert c["executions_act"] == 1 and c["executions_eval"] == 4
        assert c["executions_learn"] == 5 + (shifted if gradient == "parameter_shift" else 0)
        assert c["executions_learn_parameter_shift"] == 5 + shifted
        assert c["shots_learn"] == 10 * c["executions_learn"] and c["shots_act"] == 10
        assert c["executions_total"] == 1 + 4 + c["executions_learn"]


def test_execution_counts_of_a_dqn_loss_and_an_nn():
    from torchrl.modules import QValueActor
    from torchrl.data import Categorical
    from torchrl.objectives import DQNLoss
    from tensordict import TensorDict

    module, _ = make_qnet("pqc1", 3, 3, layers=2)
    actor = QValueActor(module, spec=Categorical(3), action_space="categorical")
    loss = DQNLoss(actor, delay_value=True, double_dqn=True, action_space=Categorical(3))
    batch = TensorDict({"observation": torch.rand(8, 3), "action": torch.randint(3, (8,)),
                        "next": {"observation": torch.rand(8, 3), "reward": torch.rand(8, 1),
                                 "done": torch.zeros(8, 1, dtype=torch.bool),
                                 "terminated": torch.zeros(8, 1, dtype=torch.bool)}}, [8])
    loss(batch)["loss"].backward()
    c = execution_counts(actor)
    # online on s (with gradient), online on s' and target on s' (detached parameters)
    assert c["executions_learn"] == 3 * 8
    assert c["executions_learn_parameter_shift"] == 3 * 8 + 2 * 8 * (3 * 3 * 3 + 2 * 3)
    # the analysis derives these from a kept run's iterations (runs logged before the counters)
    from qdrl_torchrl.models.shots import update_executions

    per_update = update_executions(module.spec, 8)
    assert per_update == {k: c[k] for k in per_update}
    assert c["shots_total"] == 0  # exact expectation values
    assert execution_counts(make_qnet("nn", 3, 3, units=[4, 4])[0]) == {}


# --------------------------------------------------------------------------------------------
# config keys


def _config(*overrides):
    from hydra import compose, initialize_config_dir

    from qdrl_torchrl.config import CONF_DIR, to_config

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return to_config(compose(config_name="config", overrides=list(overrides)))


def test_config_keys_default_to_exact_and_are_checked():
    from qdrl_torchrl.config import ConfigError

    a = _config("arch=pqc3", "env=3x3").arch
    assert (a.shots, a.gradient, a.noise) == (None, "exact", None)
    a = _config("arch=pqc3", "env=3x3", "arch.shots=1000", "arch.gradient=parameter_shift").arch
    assert (a.shots, a.gradient) == (1000, "parameter_shift")
    for overrides, message in (
        (("arch.shots=0",), "arch.shots: expected null"),
        (("arch.gradient=adjoint",), "arch.gradient: expected one of exact, parameter_shift"),
        (("arch.noise=0.01", "arch.gradient=parameter_shift"), "arch.gradient: expected 'exact' with noise"),
    ):
        with pytest.raises(ConfigError, match=message):
            _config("arch=pqc3", "env=3x3", *overrides)
    with pytest.raises(ConfigError, match="for arch=nn"):
        _config("arch=nn", "env=3x3", "arch.shots=10")
    # lockstep groups take shots and parameter shift (their members' single runs side by side,
    # tests/test_lockstep_options.py), and noise (stacked)
    assert _config("arch=pqc3", "env=3x3", "arch.shots=10", "lockstep=2", "seed=0").lockstep == 2
    assert _config("arch=pqc3", "env=3x3", "arch.gradient=parameter_shift", "lockstep=2", "seed=0").lockstep == 2
    assert _config("arch=pqc3", "env=3x3", "arch.noise=0.001", "lockstep=2", "seed=0").lockstep == 2


def test_shots_and_noise_give_a_run_name_of_their_own():
    """A sweep over shots or noise never puts two of its runs, or an exact run, in one run dir."""
    from qdrl_torchrl.plan import make_plan

    sizes = [make_plan(_config("arch=pqc3", "env=3x3", "layers=2", *extra)).size for extra in (
        (), ("arch.noise=0.001",), ("arch.noise=0.0001",), ("arch.shots=1000",),
        ("arch.shots=1000", "arch.gradient=parameter_shift"), ("arch.noise=0",))]
    assert sizes == ["L2", "L2-p0.001", "L2-p0.0001", "L2-N1000", "L2-N1000-shift", "L2"]


def test_shots_make_a_static_world_evaluate_all_its_episodes():
    """With shot noise the greedy policy is random: one episode no longer stands for ten."""
    from qdrl_torchrl.plan import make_plan

    assert make_plan(_config("arch=pqc1", "env=3x3", "layers=2")).eval_mode == "single-deterministic"
    assert make_plan(_config("arch=pqc1", "env=3x3", "layers=2", "arch.shots=100")).eval_mode == "batched"
    assert make_plan(_config("arch=pqc1", "env=3x3", "layers=2", "arch.noise=0.01")).eval_mode == "single-deterministic"
