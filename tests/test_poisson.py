"""PoissonDraws: RandomState.poisson's draws and stream state, bit for bit, through NumPy's own
sampler; its refusals; its fallbacks; and the sensor network that uses it."""

import copy
import pickle

import numpy as np
import pytest

from usvauv_mj.suite.poisson import POISSON_LAM_MAX, PoissonDraws, poisson_library
from usvauv_mj.suite.sensor_network import NetworkConfig, SensorNetwork


def _state(r: np.random.RandomState):
    kind, key, pos, has_gauss, gauss = r.get_state()
    return kind, key.tobytes(), pos, has_gauss, gauss


def test_the_shim_is_built_here():
    # the fast path is what the tests below compare (NumPy >= 1.17 ships libnpyrandom.a)
    assert poisson_library() is not None


@pytest.mark.parametrize("lam", [
    [3.0, 5.0, 8.0, 12.0] * 7 + [3.0, 5.0],  # the paper's rates
    [0.0, 1e-9, 0.5, 9.999999, 10.0, 10.5, 37.0, 1e3, 1e6, 1e12],  # both samplers, edges
])
def test_draws_and_stream_equal_random_state_poisson(lam):
    lam = np.array(lam)
    ref, new = np.random.RandomState(11), np.random.RandomState(11)
    draws, out = PoissonDraws(lam), np.empty(len(lam), np.int64)
    for _ in range(3000):
        expected = ref.poisson(lam)
        got = draws.draw(new, out)
        assert got is out
        assert np.array_equal(got, expected)
    assert _state(ref) == _state(new)
    assert ref.standard_normal() == new.standard_normal()


def test_a_new_random_state_or_output_array_is_picked_up():
    lam = np.array([2.0, 4.0, 15.0])
    draws = PoissonDraws(lam)
    for seed in (1, 2):
        ref, new = np.random.RandomState(seed), np.random.RandomState(seed)
        for _ in range(3):
            out = np.empty(3, np.int64)
            assert np.array_equal(draws.draw(new, out), ref.poisson(lam))
    lam[:] = [50.0, 0.0, 3.0]  # read at every draw, not copied
    ref, new = np.random.RandomState(3), np.random.RandomState(3)
    assert np.array_equal(draws.draw(new, np.empty(3, np.int64)), ref.poisson(lam))


@pytest.mark.parametrize("bad, why", [(-1.0, "< 0"), (np.nan, "NaN"),
                                      (2 * POISSON_LAM_MAX, "too large")])
def test_refused_means_raise_and_draw_nothing(bad, why):
    lam = np.array([3.0, bad, 5.0])
    r = np.random.RandomState(5)
    before = _state(r)
    with pytest.raises(ValueError, match=why) as err:
        PoissonDraws(lam).draw(r, np.empty(3, np.int64))
    assert "lam[1]" in str(err.value)
    assert _state(r) == before
    with pytest.raises(ValueError):  # NumPy refuses the same means
        np.random.RandomState(5).poisson(lam)


def test_other_inputs_fall_back_to_random_poisson():
    ints = np.array([3, 5, 8])  # not float64: random.poisson draws
    ref, new = np.random.RandomState(4), np.random.RandomState(4)
    assert np.array_equal(PoissonDraws(ints).draw(new, np.empty(3, np.int64)),
                          ref.poisson(ints))
    lam = np.array([3.0, 5.0, 8.0])
    g_ref, g_new = np.random.default_rng(4), np.random.default_rng(4)  # a Generator
    assert np.array_equal(PoissonDraws(lam).draw(g_new, np.empty(3, np.int64)),
                          g_ref.poisson(lam))
    ref, new = np.random.RandomState(4), np.random.RandomState(4)
    out = np.empty(3)  # float output: filled by random.poisson
    PoissonDraws(lam).draw(new, out)
    assert np.array_equal(out, ref.poisson(lam))


def test_copies_are_built_anew():
    lam = np.array([3.0, 12.0])
    for twin in (copy.deepcopy(PoissonDraws(lam)), pickle.loads(pickle.dumps(PoissonDraws(lam)))):
        ref, new = np.random.RandomState(9), np.random.RandomState(9)
        assert np.array_equal(twin.draw(new, np.empty(2, np.int64)), ref.poisson(twin.lam))


def test_network_generation_is_the_random_poisson_formula():
    cfg = NetworkConfig()
    net, ref = SensorNetwork(cfg), SensorNetwork(cfg)
    net.reset(np.random.RandomState(0), 2)
    ref.reset(np.random.RandomState(0), 2)
    r_net, r_ref = np.random.RandomState(1), np.random.RandomState(1)
    for _ in range(400):  # long enough to fill some buffers (the loss term)
        net.generate(r_net)
        ref.buffers = ref.buffers + r_ref.poisson(ref.rates)  # the formula it replaced
        over = ref.buffers - cfg.capacity_units
        ref.lost_units += float(over[over > 0].sum())
        np.minimum(ref.buffers, cfg.capacity_units, out=ref.buffers)
        assert net.buffers.tobytes() == ref.buffers.tobytes()
        assert net.lost_units == ref.lost_units
    assert ref.lost_units > 0
    assert _state(r_net) == _state(r_ref)
