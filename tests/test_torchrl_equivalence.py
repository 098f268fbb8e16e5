"""The project's TD3, DDPG and SAC updates (``training/td3.py``, ``ddpg.py``, ``sac.py``: plain
torch over agent ensembles) against TorchRL's own objectives on identical weights and batches:
``TD3Loss``, ``DDPGLoss`` and ``SACLoss`` give the same losses and the same gradients, and
``SoftUpdate`` the same target networks.

The ensemble weights of one member (N = 1, or the one shared-parameter member serving N = 2)
are copied into ordinary ``nn.Linear`` networks wrapped as TorchRL modules. The project's
update is observed through its optimisers: each ``step`` records the gradients it is about to
apply and the weights the loss was computed on. Where the project legitimately differs from
TorchRL's defaults, TorchRL's options are set to match, each with its reason.
"""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from tensordict import TensorDict  # noqa: E402
from tensordict.nn import TensorDictModule  # noqa: E402
from torch import nn  # noqa: E402
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator  # noqa: E402
from torchrl.objectives import DDPGLoss, SACLoss, SoftUpdate, TD3Loss  # noqa: E402

from training import config, networks, replay  # noqa: E402
from training.ddpg import DDPG  # noqa: E402
from training.sac import LOG_STD_MAX, LOG_STD_MIN, SAC  # noqa: E402
from training.td3 import TD3  # noqa: E402

# making a loss before its SoftUpdate warns that no updater is associated yet
pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")

D, B = 6, 32  # observation width, batch size
TOL = dict(rtol=1e-5, atol=1e-6)


def _cfg(algorithm: str, shared: bool = False, n_auvs: int = 1, **optim) -> config.Config:
    base = config.Config.defaults(algorithm)
    return config.override(base, {
        "env": {"n_auvs": n_auvs}, "network": {"actor_hidden": [16, 16],
                                               "critic_hidden": [16, 16], "shared": shared},
        # plain Adam: the fused kernel is not what is compared here
        "optim": {"fused_adam": False, "tau": 0.05, **optim}})


def _batch(n_agents: int, seed: int):
    """A team batch (N, B, ...) as the replay buffer samples it; some transitions terminal."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n_agents, B, D, generator=g)
    act = torch.rand(n_agents, B, 2, generator=g) * 2 - 1
    rew = torch.randn(n_agents, B, 1, generator=g)
    nxt = torch.randn(n_agents, B, D, generator=g)
    not_done = (torch.rand(1, B, 1, generator=g) > 0.2).float()
    return obs, act, rew, nxt, not_done


def _td(batch) -> TensorDict:
    """One learner's batch (1, B', ...) as a TorchRL TensorDict of B' transitions."""
    obs, act, rew, nxt, not_done = (x[0] for x in batch)
    terminated = not_done == 0
    return TensorDict({
        "observation": obs, "action": act,
        ("next", "observation"): nxt, ("next", "reward"): rew,
        ("next", "terminated"): terminated, ("next", "done"): terminated,
    }, batch_size=[obs.shape[0]])


# -- the ensemble's member m as plain torch modules --------------------------------------------
def _mlp(ens: networks.EnsembleMLP, m: int, head: nn.Module | None = None) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, layer in enumerate(ens.layers):
        w = layer.weight[m].detach()  # (in, out): the ensemble computes x @ W + b
        lin = nn.Linear(w.shape[0], w.shape[1])
        with torch.no_grad():
            lin.weight.copy_(w.T)
            lin.bias.copy_(layer.bias[m, 0].detach())
        layers.append(lin)
        if i < len(ens.layers) - 1:
            layers.append(nn.ReLU())
    if head is not None:
        layers.append(head)
    return nn.Sequential(*layers)


def _linear_params(ens: networks.EnsembleMLP, m: int) -> list[torch.Tensor]:
    """Member m's parameters in ``nn.Linear`` layout, layer by layer (weight, bias)."""
    out = []
    for layer in ens.layers:
        out += [layer.weight[m].detach().T, layer.bias[m, 0].detach()]
    return out


def _grads_of(ens_grads: list[torch.Tensor], m: int) -> list[torch.Tensor]:
    """Member m's slice of an ensemble's gradients (weight, bias per layer) in nn.Linear
    layout."""
    out = []
    for w, b in zip(ens_grads[0::2], ens_grads[1::2], strict=True):
        out += [w[m].T, b[m, 0]]
    return out


class _Critic(nn.Module):
    def __init__(self, net: nn.Sequential) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs, act):
        return self.net(torch.cat([obs, act], -1))


def _q_operator(ens, m) -> ValueOperator:
    return ValueOperator(_Critic(_mlp(ens, m)), in_keys=["observation", "action"])


def _set_params(params, tensors: list[torch.Tensor]) -> None:
    """Copies ``tensors`` (nn.Linear order) into a TorchRL loss's parameter TensorDict
    (for several Q-networks: stacked on dim 0)."""
    leaves = [v for _, v in sorted(params.flatten_keys(".").items(), key=_layer_order)]
    assert len(leaves) == len(tensors)
    with torch.no_grad():
        for leaf, t in zip(leaves, tensors, strict=True):
            leaf.data.copy_(t.expand_as(leaf))


def _layer_order(item):
    """(layer index, weight before bias) for keys like ``module.net.2.weight``."""
    key = item[0].split(".")
    idx = [int(k) for k in key if k.isdigit()]
    return idx[-1], key[-1] != "weight"


def _leaves(params) -> list[torch.Tensor]:
    return [v for _, v in sorted(params.flatten_keys(".").items(), key=_layer_order)]


def _grads(params) -> list[torch.Tensor]:
    return [v.grad for v in _leaves(params)]


def _spy(learner, names: dict[str, tuple[str, ...]]) -> list[dict]:
    """Wraps the learner's optimisers: each ``step`` records the gradients it applies and
    the weights of ``names[opt]`` at that moment (before the step)."""
    seen: list[dict] = []
    for opt_name, modules in names.items():
        opt = getattr(learner, opt_name)
        real = opt.step

        def step(*a, _real=real, _name=opt_name, _modules=modules, **k):
            params = [p for g in getattr(learner, _name).param_groups for p in g["params"]]
            seen.append(dict(opt=_name, grads=[p.grad.detach().clone() for p in params],
                             weights={m: _snapshot(getattr(learner, m)) for m in _modules}))
            return _real(*a, **k)

        opt.step = step
    return seen


def _snapshot(module) -> networks.EnsembleMLP:
    import copy

    return copy.deepcopy(module)


def _assert_close(got: list, want: list) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        torch.testing.assert_close(g, w, **TOL)


# -- TD3 and DDPG ------------------------------------------------------------------------------
def _deterministic_loss(algorithm, learner, m: int, actor, critic, actor_t, critic_t):
    """TorchRL's loss on member m of the given ensembles, and its ``SoftUpdate``.

    The updater is made first, as a TorchRL training script does at its start: making it
    copies the online networks into the targets; the targets are then set to the given ones
    (a state in the middle of training)."""
    actor_mod = TensorDictModule(_mlp(actor, m, nn.Tanh()), in_keys=["observation"],
                                 out_keys=["action"])
    if algorithm == "td3":
        o = learner.cfg.optim
        loss = TD3Loss(actor_mod, _q_operator(critic, m), num_qvalue_nets=2,
                       bounds=(-1.0, 1.0),
                       # the project's critic loss is the squared TD error (paper Table II's
                       # TD3), not TorchRL's default smooth L1
                       loss_function="l2",
                       policy_noise=o.target_noise_std, noise_clip=o.target_noise_clip)
        n = learner.n
        q_params = [torch.stack([p, q]) for p, q in zip(
            _linear_params(critic, m), _linear_params(critic, n + m), strict=True)]
        q_target = [torch.stack([p, q]) for p, q in zip(
            _linear_params(critic_t, m), _linear_params(critic_t, n + m), strict=True)]
        _set_params(loss.qvalue_network_params, q_params)
        q_target_params = loss.target_qvalue_network_params
    else:
        # DDPG: the same squared TD error; target actor and critic (Lillicrap et al. 2016)
        loss = DDPGLoss(actor_mod, _q_operator(critic, m), loss_function="l2",
                        delay_actor=True, delay_value=True)
        _set_params(loss.value_network_params, _linear_params(critic, m))
        q_target = _linear_params(critic_t, m)
        q_target_params = loss.target_value_network_params
    _set_params(loss.actor_network_params, _linear_params(actor, m))
    updater = SoftUpdate(loss, tau=learner.cfg.optim.tau)
    _set_params(q_target_params, q_target)
    _set_params(loss.target_actor_network_params, _linear_params(actor_t, m))
    loss.make_value_estimator(gamma=learner.cfg.optim.gamma)
    return loss, updater


@pytest.mark.parametrize("algorithm,shared", [("td3", False), ("td3", True), ("ddpg", False)])
def test_td3_and_ddpg_match_torchrl(algorithm, shared):
    """Two updates: the first critic-only (TD3's policy delay 2: TorchRL's loss has no delay,
    its training loop skips the actor step, as the project's update does), the second with
    the actor step and the soft target updates. DDPG (policy delay 1) updates all at once."""
    n_auvs = 2 if shared else 1
    cfg = _cfg(algorithm, shared=shared, n_auvs=n_auvs)
    torch.manual_seed(0)
    learner = (TD3 if algorithm == "td3" else DDPG)(cfg, D)
    # targets that differ from the online nets, so that every term is exercised
    with torch.no_grad():
        for p in (*learner.actor_target.parameters(), *learner.critic_target.parameters()):
            p.add_(0.05 * torch.randn_like(p))
    seen = _spy(learner, {"critic_opt": ("actor", "critic", "actor_target", "critic_target"),
                          "actor_opt": ("actor", "critic")})
    delay = cfg.optim.policy_delay
    assert delay == (2 if algorithm == "td3" else 1)
    for k in range(delay):
        before_t = (_snapshot(learner.actor_target), _snapshot(learner.critic_target))
        batch = _batch(n_auvs, seed=10 + k)
        if shared:  # one learner for both AUVs: the team batch folded to 2B transitions
            batch = replay.fold_agents(batch)
        td = _td(batch)
        n_seen = len(seen)
        torch.manual_seed(100 + k)  # the same target-smoothing noise draw in both
        out = learner.update(batch)
        crit = seen[n_seen]
        assert crit["opt"] == "critic_opt"
        w = crit["weights"]
        loss, _ = _deterministic_loss(algorithm, learner, 0, w["actor"], w["critic"],
                                      w["actor_target"], w["critic_target"])
        torch.manual_seed(100 + k)
        if algorithm == "td3":
            loss_q, meta = loss.value_loss(td)
            q_leaves = loss.qvalue_network_params
        else:
            loss_q, meta = loss.loss_value(td)
            q_leaves = loss.value_network_params
        # the project reports the critic loss per agent (the sum over members / N)
        torch.testing.assert_close(out["critic_loss"], loss_q.detach(), **TOL)
        loss_q.backward()
        want = _grads(q_leaves)
        got = _grads_of(crit["grads"], 0)
        if algorithm == "td3":  # critic 0 and critic 1 of the member: TorchRL stacks them
            got = [torch.stack([a, b]) for a, b in zip(got, _grads_of(crit["grads"], 1),
                                                       strict=True)]
        _assert_close(got, want)
        actor_steps = [s for s in seen[n_seen:] if s["opt"] == "actor_opt"]
        if k < delay - 1:  # no actor step, no target update yet (Algorithm 1)
            assert not actor_steps
            for a, b in zip((learner.actor_target, learner.critic_target), before_t,
                            strict=True):
                _assert_close(list(a.parameters()), list(b.parameters()))
            continue
        (act,) = actor_steps
        # the project's actor step follows its critic step: TorchRL's actor loss on the
        # critic as it was then
        wa = act["weights"]
        loss, updater = _deterministic_loss(algorithm, learner, 0, wa["actor"], wa["critic"],
                                            before_t[0], before_t[1])
        loss_a, _ = loss.actor_loss(td) if algorithm == "td3" else loss.loss_actor(td)
        torch.testing.assert_close(out["actor_loss"], loss_a.detach(), **TOL)
        loss_a.backward()
        _assert_close(_grads_of(act["grads"], 0), _grads(loss.actor_network_params))
        # SoftUpdate from the updated online nets gives the project's targets
        _set_params(loss.actor_network_params, _linear_params(learner.actor, 0))
        if algorithm == "td3":
            _set_params(loss.qvalue_network_params, [torch.stack([p, q]) for p, q in zip(
                _linear_params(learner.critic, 0), _linear_params(learner.critic, 1),
                strict=True)])
        else:
            _set_params(loss.value_network_params, _linear_params(learner.critic, 0))
        updater.step()
        _assert_close(_linear_params(learner.actor_target, 0),
                      _leaves(loss.target_actor_network_params))
        if algorithm == "td3":
            want_t = _leaves(loss.target_qvalue_network_params)
            got_t = [torch.stack([p, q]) for p, q in zip(
                _linear_params(learner.critic_target, 0),
                _linear_params(learner.critic_target, 1), strict=True)]
        else:
            want_t = _leaves(loss.target_value_network_params)
            got_t = _linear_params(learner.critic_target, 0)
        _assert_close(got_t, want_t)


# -- SAC ---------------------------------------------------------------------------------------
class _GaussianHead(nn.Module):
    """The project's actor head: [mean, log σ] with log σ clamped to [LOG_STD_MIN,
    LOG_STD_MAX], σ = exp(log σ) (TorchRL's NormalParamExtractor would map σ through a biased
    softplus instead)."""

    def __init__(self, net: nn.Sequential) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs):
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()


def _sac_loss(learner, actor, critic, critic_t) -> tuple[SACLoss, SoftUpdate]:
    n = learner.n
    module = TensorDictModule(_GaussianHead(_mlp(actor, 0)), in_keys=["observation"],
                              out_keys=["loc", "scale"])
    # tanh of a Normal on [-1, 1], no location squashing: the project's tanh-Gaussian
    actor_mod = ProbabilisticActor(module, in_keys=["loc", "scale"], out_keys=["action"],
                                   distribution_class=TanhNormal,
                                   distribution_kwargs={"low": -1.0, "high": 1.0,
                                                        "tanh_loc": False})
    loss = SACLoss(actor_mod, _q_operator(critic, 0), num_qvalue_nets=2,
                   # the project's critic loss is the squared TD error (Haarnoja et al. 2018)
                   loss_function="l2",
                   # α starts at 1 (log α = 0) and is learned with target entropy −|A| = −2
                   alpha_init=1.0, fixed_alpha=False, target_entropy=-2.0,
                   # no target actor in SAC; target critics soft-updated (delay_qvalue)
                   delay_actor=False, delay_qvalue=True)
    _set_params(loss.qvalue_network_params, [torch.stack([p, q]) for p, q in zip(
        _linear_params(critic, 0), _linear_params(critic, n), strict=True)])
    _set_params(loss.actor_network_params, _linear_params(actor, 0))
    updater = SoftUpdate(loss, tau=learner.cfg.optim.tau)
    _set_params(loss.target_qvalue_network_params, [torch.stack([p, q]) for p, q in zip(
        _linear_params(critic_t, 0), _linear_params(critic_t, n), strict=True)])
    loss.make_value_estimator(gamma=learner.cfg.optim.gamma)
    return loss, updater


SAC_TOL = dict(rtol=1e-4, atol=1e-5)  # TorchRL's log-prob inverts the tanh (atanh) in float32


@pytest.mark.parametrize("shared", [False, True])
def test_sac_matches_torchrl(shared):
    n_auvs = 2 if shared else 1
    cfg = _cfg("sac", shared=shared, n_auvs=n_auvs)
    torch.manual_seed(0)
    learner = SAC(cfg, D)
    with torch.no_grad():
        for p in learner.critic_target.parameters():
            p.add_(0.05 * torch.randn_like(p))
        learner.log_alpha.fill_(-0.3)  # α ≠ 1, so that the temperature term is checked
    seen = _spy(learner, {"critic_opt": ("actor", "critic", "critic_target"),
                          "actor_opt": ("critic",), "alpha_opt": ()})
    batch = _batch(n_auvs, seed=7)
    if shared:
        batch = replay.fold_agents(batch)
    td = _td(batch)
    torch.manual_seed(123)
    out = learner.update(batch)
    crit, act, alpha = seen
    assert (crit["opt"], act["opt"], alpha["opt"]) == ("critic_opt", "actor_opt", "alpha_opt")

    def fresh(critic):
        loss, updater = _sac_loss(learner, crit["weights"]["actor"], critic,
                                  crit["weights"]["critic_target"])
        with torch.no_grad():
            loss.log_alpha.fill_(-0.3)
        return loss, updater

    # the critic loss on the weights before the update, the same draws of a' ~ π(s')
    loss, _ = fresh(crit["weights"]["critic"])
    torch.manual_seed(123)
    got = loss(td)
    torch.testing.assert_close(out["critic_loss"], got["loss_qvalue"].detach(), **SAC_TOL)
    got["loss_qvalue"].backward()
    want = _grads(loss.qvalue_network_params)
    grads = [torch.stack([a, b]) for a, b in zip(_grads_of(crit["grads"], 0),
                                                 _grads_of(crit["grads"], 1), strict=True)]
    for g, w in zip(grads, want, strict=True):
        torch.testing.assert_close(g, w, **SAC_TOL)
    # the actor and temperature losses follow the project's critic step: the same draws
    # (the critic's a' first, then a ~ π(s)) on the critic as it was then
    loss, updater = fresh(act["weights"]["critic"])
    torch.manual_seed(123)
    got = loss(td)
    torch.testing.assert_close(out["actor_loss"], got["loss_actor"].detach(), **SAC_TOL)
    torch.testing.assert_close(out["alpha"], got["alpha"].detach(), **SAC_TOL)
    (got["loss_actor"] + got["loss_alpha"]).backward()
    for g, w in zip(_grads_of(act["grads"], 0), _grads(loss.actor_network_params),
                    strict=True):
        torch.testing.assert_close(g, w, **SAC_TOL)
    torch.testing.assert_close(alpha["grads"][0].reshape(()), loss.log_alpha.grad.reshape(()),
                               **SAC_TOL)
    # SoftUpdate of the target critics from the updated critics (every step in SAC)
    _set_params(loss.qvalue_network_params, [torch.stack([p, q]) for p, q in zip(
        _linear_params(learner.critic, 0), _linear_params(learner.critic, learner.n),
        strict=True)])
    updater.step()
    got_t = [torch.stack([p, q]) for p, q in zip(
        _linear_params(learner.critic_target, 0),
        _linear_params(learner.critic_target, learner.n), strict=True)]
    _assert_close(got_t, _leaves(loss.target_qvalue_network_params))
