"""Today's TD3 / DDPG update against the first written-out one (``training.reference``'s
``WrittenOutTD3``, kept unchanged as the oracle): on the same batches and noise draws, the
same losses, the same parameters of every network and the same optimiser states, bit for bit
(``torch.equal``), through actor steps, target updates and a checkpoint round trip; and the
replay buffer's sample equals the advanced indexing it replaced."""

from __future__ import annotations

import copy

import pytest

torch = pytest.importorskip("torch")

from training import config, replay  # noqa: E402
from training.ddpg import DDPG  # noqa: E402
from training.reference import WRITTEN_OUT  # noqa: E402
from training.td3 import TD3  # noqa: E402

LEARNERS = {"td3": TD3, "ddpg": DDPG}
D, B, K = 16, 64, 12  # the paper's N = 2 state width and batch; updates per case
MODULES = ("actor", "critic", "actor_target", "critic_target")

CASES = [
    ("td3", {}), ("td3", {"network": {"shared": True}}), ("ddpg", {}),
    ("ddpg", {"network": {"shared": True}}), ("td3", {"env": {"n_auvs": 1}}),
    ("td3", {"env": {"n_auvs": 3}, "optim": {"policy_delay": 3}}),
    # the shipped recipe's TD3+BC prior and critic warm-up, a reward scale, no fused Adam
    ("td3", {"optim": {"prior": "greedy", "actor_warmup_updates": 2, "fused_adam": False},
             "env": {"reward_scale": 0.5, "action_frame": "target"},
             "network": {"shared": True}}),
    # a batch shorter than networks.NARROW: every product untransposed
    ("td3", {"replay_buffer": {"batch_size": 4}}),
    # hidden layers narrower than networks.NARROW: transposed products inside the networks
    ("td3", {"network": {"actor_hidden": [6, 3, 7], "critic_hidden": [5, 4]}}),
]


def _batch(cfg, seed: int):
    """A fixed replay batch (N, B, ...) as the buffer hands it out (folded when shared)."""
    n, b = cfg.env.n_auvs, cfg.replay_buffer.batch_size
    g = torch.Generator().manual_seed(seed)
    batch = (torch.randn(n, b, D, generator=g), torch.rand(n, b, 2, generator=g) * 2 - 1,
             torch.randn(n, b, 1, generator=g) * 10, torch.randn(n, b, D, generator=g),
             (torch.rand(1, b, 1, generator=g) > 0.2).float())
    return replay.fold_agents(batch) if cfg.network.shared else batch


def _cfg(algorithm: str, sections: dict):
    sections = copy.deepcopy(sections)
    sections["env"] = {"n_auvs": 2, **sections.get("env", {})}
    return config.override(config.Config.defaults(algorithm), sections)


def _equal(a: torch.Tensor, b: torch.Tensor) -> bool:
    """Bit for bit (NaN where NaN: TD3's actor loss before its first actor step)."""
    return torch.equal(a, b) or (bool(a.isnan().all()) and bool(b.isnan().all())
                                 and a.shape == b.shape)


def _assert_same_learners(new, old) -> None:
    for m in MODULES:
        for (name, p), q in zip(getattr(new, m).named_parameters(),
                                getattr(old, m).parameters(), strict=True):
            assert torch.equal(p, q), f"{m}.{name}"
    for opt in ("actor_opt", "critic_opt"):
        a, b = getattr(new, opt).state_dict()["state"], getattr(old, opt).state_dict()["state"]
        assert a.keys() == b.keys()
        for i in a:
            for k in ("step", "exp_avg", "exp_avg_sq"):
                assert torch.equal(a[i][k], b[i][k]), f"{opt} {i} {k}"
    assert new.n_critic_updates == old.n_critic_updates


@pytest.mark.parametrize("algorithm,sections", CASES)
def test_the_update_equals_the_first_written_out_one_bit_for_bit(algorithm, sections):
    """K updates on fixed batches: every loss, parameter and optimiser state ``torch.equal``;
    halfway, both learners go through a checkpoint (a fresh pair loads it) and go on."""
    cfg = _cfg(algorithm, sections)
    torch.manual_seed(0)
    new = LEARNERS[algorithm](cfg, D)
    torch.manual_seed(0)
    old = WRITTEN_OUT[algorithm](cfg, D)
    start = [p.clone() for p in new.actor.parameters()]
    for k in range(K):
        if k == K // 2:  # a resumed run: fresh learners from the checkpoints
            sd_new, sd_old = copy.deepcopy(new.state_dict()), copy.deepcopy(old.state_dict())
            new, old = LEARNERS[algorithm](cfg, D), WRITTEN_OUT[algorithm](cfg, D)
            new.load_state_dict(sd_new)
            old.load_state_dict(sd_old)
        batch = _batch(cfg, seed=k)
        torch.manual_seed(100 + k)
        got = new.update(batch)
        torch.manual_seed(100 + k)
        want = old.update(batch)
        assert got.keys() == want.keys() == {"critic_loss", "q_mean", "actor_loss"}
        for key in want:
            assert _equal(got[key], want[key]), (k, key, got[key], want[key])
        _assert_same_learners(new, old)
        assert torch.is_grad_enabled()  # the update restores autograd's mode
    # the comparison is not of two untouched actors
    assert any(not torch.equal(p, q) for p, q in zip(new.actor.parameters(), start,
                                                      strict=True))


def test_a_copied_learner_updates_its_own_parameters():
    """A deep copy (its cached parameter views made anew) goes on bit for bit like the
    original, and its updates change its own parameters, not the original's."""
    cfg = _cfg("td3", {})
    torch.manual_seed(0)
    learner = TD3(cfg, D)
    for k in range(3):  # the caches exist (an actor step included)
        learner.update(_batch(cfg, k))
    twin = copy.deepcopy(learner)
    before = [p.clone() for p in learner.critic.parameters()]
    for k in range(3, 5):
        torch.manual_seed(k)
        want = learner.update(_batch(cfg, k))
        torch.manual_seed(k)
        got = twin.update(_batch(cfg, k))
        for key in want:
            assert _equal(got[key], want[key])
    for m in MODULES:
        for p, q in zip(getattr(twin, m).parameters(), getattr(learner, m).parameters(),
                        strict=True):
            assert torch.equal(p, q) and p.data_ptr() != q.data_ptr()
    # the twin's own steps: an update of the twin alone leaves the original where it is
    after = [p.clone() for p in learner.critic.parameters()]
    twin.update(_batch(cfg, 9))
    assert all(torch.equal(p, q) for p, q in zip(learner.critic.parameters(), after,
                                                 strict=True))
    assert not all(torch.equal(p, q) for p, q in zip(after, before, strict=True))


def test_the_update_restores_autograds_mode_after_an_error():
    cfg = _cfg("td3", {})
    learner = TD3(cfg, D)
    obs, act, rew, next_obs, not_done = _batch(cfg, 0)
    with pytest.raises(RuntimeError):
        learner.update((obs, act, rew, next_obs[..., :3], not_done))  # a wrong width
    assert torch.is_grad_enabled()


def _indexed(buf: replay.ReplayBuffer, idx: torch.Tensor) -> tuple:
    """The buffer's previous sample: advanced indexing."""
    return (buf.obs[:, idx], buf.act[:, idx], buf.rew[:, idx], buf.next_obs[:, idx],
            buf.not_done[:, idx])


def test_the_replay_sample_equals_advanced_indexing():
    """The same rows in the same layout (contiguous), a wrapped ring included, and the same
    generator stream."""
    buf = replay.ReplayBuffer(50, 2, D, 2, seed=3)
    g = torch.Generator().manual_seed(1)
    for t in (30, 30):  # the second chunk wraps the ring
        buf.extend(torch.randn(t, 2, D, generator=g), torch.rand(t, 2, 2, generator=g),
                   torch.randn(t, 2, generator=g), torch.randn(t, 2, D, generator=g),
                   torch.rand(t, generator=g) > 0.9)
    state = buf.gen.get_state()
    got = buf.sample(64)
    buf.gen.set_state(state)
    idx = torch.randint(0, buf.size, (64,), generator=buf.gen)
    for a, b in zip(got, _indexed(buf, idx), strict=True):
        assert torch.equal(a, b) and a.stride() == b.stride() and a.is_contiguous()
