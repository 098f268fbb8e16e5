"""The fast training path against its oracles: the written-out updates equal the
previous autograd updates (``training/reference.py``) in losses and parameters, the ensemble
MLP's written-out backward equals autograd's, ``FusedAdam`` equals ``torch.optim.Adam`` bit
for bit, and the NumPy collector gives the transitions of the TensorDict path it replaced.
(TorchRL's objectives are the reference in ``tests/test_torchrl_equivalence.py``.)"""

from __future__ import annotations

import copy

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from training import collector, config, networks, replay  # noqa: E402
from training.ddpg import DDPG  # noqa: E402
from training.envs import make_env  # noqa: E402
from training.reference import REFERENCES, plain_forward  # noqa: E402
from training.sac import SAC  # noqa: E402
from training.td3 import TD3  # noqa: E402
from usvauv_mj.policies.actors import NumpyActor  # noqa: E402

LEARNERS = {"td3": TD3, "ddpg": DDPG, "sac": SAC}
D, B = 16, 64  # the paper's N = 2 state width and batch


def _batch(n: int, seed: int):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(n, B, D, generator=g), torch.rand(n, B, 2, generator=g) * 2 - 1,
            torch.randn(n, B, 1, generator=g), torch.randn(n, B, D, generator=g),
            (torch.rand(1, B, 1, generator=g) > 0.2).float())


def _pair(algorithm: str, n_auvs: int = 2, **sections):
    """The new learner and the reference one, with the same initial weights."""
    cfg = config.override(config.Config.defaults(algorithm),
                          {"env": {"n_auvs": n_auvs, **sections.pop("env", {})}, **sections})
    torch.manual_seed(0)
    new = LEARNERS[algorithm](cfg, D)
    torch.manual_seed(0)
    ref = REFERENCES[algorithm](cfg, D)
    return cfg, new, ref


CASES = [
    ("td3", {}), ("td3", {"network": {"shared": True}}), ("ddpg", {}),
    ("ddpg", {"network": {"shared": True}}), ("sac", {}), ("sac", {"network": {"shared": True}}),
    # the shipped recipe's TD3+BC prior and critic warm-up, a reward scale, no fused Adam
    ("td3", {"optim": {"prior": "greedy", "actor_warmup_updates": 2, "fused_adam": False},
             "env": {"reward_scale": 0.5, "action_frame": "target"},
             "network": {"shared": True}}),
]


@pytest.mark.parametrize("algorithm,sections", CASES)
def test_the_update_equals_the_previous_one(algorithm, sections):
    """Eight updates on the same batches and noise draws (TD3: four actor steps and target
    updates): the same losses and the same parameters of every network, to round-off."""
    cfg, new, ref = _pair(algorithm, **copy.deepcopy(sections))
    modules = [k for k in ("actor", "critic", "actor_target", "critic_target")
               if hasattr(new, k)]
    for k in range(8):
        batch = _batch(2, seed=k)
        if cfg.network.shared:
            batch = replay.fold_agents(batch)
        torch.manual_seed(100 + k)
        got = new.update(batch)
        torch.manual_seed(100 + k)
        want = ref.update(batch)
        assert got.keys() == want.keys()
        for key in want:
            torch.testing.assert_close(got[key], want[key], rtol=1e-5, atol=1e-6,
                                       equal_nan=True)
        for m in modules:
            for p, q in zip(getattr(new, m).parameters(), getattr(ref, m).parameters(),
                            strict=True):
                # Adam divides by sqrt(v): an element whose gradient is ~0 turns a round-off
                # difference into up to one step (lr 1e-3); 2e-5 is 2 % of one
                torch.testing.assert_close(p, q, rtol=1e-5, atol=2e-5)
    if algorithm == "sac":
        torch.testing.assert_close(new.log_alpha, ref.log_alpha, rtol=1e-5, atol=2e-5)
    else:  # the actor moved (the comparison is not of two untouched actors)
        start = LEARNERS[algorithm](cfg, D)
        assert any(not torch.equal(p, q) for p, q in zip(
            new.actor.parameters(), start.actor.parameters(), strict=True))


@pytest.mark.parametrize("out", [1, 2, 4, 16])
def test_the_written_out_backward_equals_autograd(out):
    """Every output width (the narrow ones take the transposed products), sliced members,
    a critic read as a constant and the action columns of its input gradient."""
    torch.manual_seed(1)
    net = networks.EnsembleMLP(4, 9, [12, 10], out).double()
    x = torch.randn(4, 7, 9, dtype=torch.double, requires_grad=True)
    # autograd through the plain layers (the reference) against the one-node Function
    y_ref = plain_forward(net, x)
    y = net(x)
    torch.testing.assert_close(y, y_ref)
    dy = torch.randn_like(y)
    want = torch.autograd.grad(y_ref, [x, *net.parameters()], dy)
    got = torch.autograd.grad(y, [x, *net.parameters()], dy)
    for g, w in zip(got, want, strict=True):
        torch.testing.assert_close(g, w)
    # the autograd-free pair, members 2..3, weights constant, input columns 7..8
    sl = slice(2, 4)
    xs = x.detach()[sl]
    with torch.no_grad():
        ys, cache = net.forward_cached(xs, sl)
        grads, dx = net.backward_cached(cache, dy[sl], weights=True, input_grad=True,
                                        input_cols=slice(7, 9))
    xs_ = xs.clone().requires_grad_(True)
    y_ref = plain_forward(net, xs_, sl)
    torch.testing.assert_close(ys, y_ref)
    want = torch.autograd.grad(y_ref, [xs_, *net.parameters()], dy[sl])
    torch.testing.assert_close(dx, want[0][..., 7:9])
    for g, w in zip(grads, want[1:], strict=True):
        torch.testing.assert_close(g, w[sl])
    # frozen: the input gradient alone, and no weight gradient asked of autograd
    y = net(x, frozen=True)
    assert y.grad_fn is not None
    (gx,) = torch.autograd.grad(y, [x], dy)
    torch.testing.assert_close(gx, torch.autograd.grad(plain_forward(net, x), [x], dy)[0])
    assert torch.autograd.gradcheck(lambda v: net(v, frozen=True), (x[:, :3],))


def test_forward_cached_refuses_to_run_with_autograd_on():
    net = networks.EnsembleMLP(2, 3, [4], 1)
    with pytest.raises(RuntimeError, match="no_grad"):
        net.forward_cached(torch.randn(2, 5, 3))


def _adam_run(opt_factory, steps: int):
    torch.manual_seed(3)
    params = [torch.randn(4, 6, 5, requires_grad=True), torch.randn(4, 1, 5, requires_grad=True)]
    opt = opt_factory(params)
    g = torch.Generator().manual_seed(4)
    for _ in range(steps):
        for p in params:
            p.grad = torch.randn(p.shape, generator=g)
        opt.step()
    return params, opt


def test_fused_adam_equals_torch_adam_bit_for_bit_and_shares_its_checkpoints():
    fused = lambda ps: networks.FusedAdam(ps, lr=1e-2)  # noqa: E731
    plain = lambda ps: torch.optim.Adam(ps, lr=1e-2, fused=True)  # noqa: E731
    got, opt = _adam_run(fused, 7)
    want, ref = _adam_run(plain, 7)
    assert opt._cache is not None  # steps 2..7 took the cached path
    for p, q in zip(got, want, strict=True):
        assert torch.equal(p, q)
    for s, r in zip(opt.state.values(), ref.state.values(), strict=True):
        for k in ("step", "exp_avg", "exp_avg_sq"):
            assert torch.equal(s[k], r[k]), k
    # each step count stays its own parameter's after a load into torch's Adam and back
    sd = copy.deepcopy(opt.state_dict())
    assert sd["state"][0]["step"].item() == sd["state"][1]["step"].item() == 7.0
    params = [p.detach().clone().requires_grad_(True) for p in got]
    back = torch.optim.Adam(params, lr=1e-2, fused=True)
    back.load_state_dict(sd)
    again = networks.FusedAdam([p.detach().clone().requires_grad_(True) for p in got], lr=1e-2)
    again.load_state_dict(back.state_dict())
    assert again._cache is None
    # a registered step hook takes torch.optim's wrapped step (and still the same result)
    seen = []
    handle = opt.register_step_post_hook(lambda *a: seen.append(1))
    opt.step()
    ref.step()
    handle.remove()
    assert seen == [1]
    for p, q in zip(got, want, strict=True):
        assert torch.equal(p, q)


def _old_collect(env, actor, noise, td, n_steps, sigma):
    """The collector's previous loop (a TensorDict per step through ``env._step``)."""
    n = env.n_agents
    out = dict(obs=[], act=[], rew=[], next_obs=[], terminated=[], servicing=[])
    ended = False
    for _ in range(n_steps):
        if td is None:
            td = env.reset()
        s = td["agents", "observation"].numpy()
        a = np.clip(actor(s) + sigma * noise.standard_normal((n, 2)), -1, 1).astype(np.float32)
        td["agents", "action"] = torch.from_numpy(a)
        nxt = env._step(td)
        out["obs"].append(s)
        out["act"].append(a)
        out["rew"].append(nxt["agents", "reward"].numpy()[:, 0])
        out["next_obs"].append(nxt["agents", "observation"].numpy())
        out["terminated"].append(bool(nxt["terminated"]))
        out["servicing"].append(td["agents", "servicing"].numpy()[:, 0])
        if bool(nxt["done"]):
            td, ended = None, True
            break
        td = nxt
    return {k: np.asarray(v) for k, v in out.items()}, td, ended


@pytest.mark.parametrize("env_sections", [
    {}, {"observation": "team", "action_frame": "target", "n_auvs": 3}])
def test_the_numpy_collector_gives_the_tensordict_paths_transitions(env_sections):
    """Same seed, same actor: the same transitions chunk by chunk, across an episode end."""
    cfg = config.override(config.Config.defaults("td3"), {
        "env": {"episode_steps": 25, "sea": "ideal", **env_sections}})
    col = collector._Collector(cfg.env, seed=5, stochastic_actor=False)
    torch.manual_seed(0)
    learner = TD3(cfg, col.env.obs_dim)
    actor = networks.numpy_actor(learner.actor, cfg)
    env = make_env(cfg.env, seed=5)
    env.set_seed(5)
    noise = np.random.default_rng(5 + 7)
    td = None
    ends = 0
    for chunk in (10, 10, 10, 25):  # the third and the last chunk stop at an episode end
        got = col.collect(actor.weights, "tanh", chunk, 0.3)
        want, td, ended = _old_collect(env, NumpyActor(actor.weights), noise, td, chunk, 0.3)
        ends += ended
        assert len(got["episodes"]) == int(ended)
        for k, v in want.items():
            assert got[k].dtype == v.dtype, k
            np.testing.assert_array_equal(got[k], v, err_msg=k)
    assert ends == 2
    assert col.get_state()["noise"] == noise.bit_generator.state  # between episodes
