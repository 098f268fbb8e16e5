"""The sensor network and its upload protocol, on their own (no physics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usvauv_mj.suite.sensor_network import (
    NetworkConfig,
    SensorNetwork,
    UplinkConfig,
    Uploads,
    uplink_rate_bps,
)


def _network(xy, buffers, rates=None):
    net = SensorNetwork(NetworkConfig(n_nodes=len(xy)))
    net.reset(np.random.RandomState(0), n_auvs=2)
    net.xy = np.asarray(xy, float)
    net.positions = np.column_stack([net.xy, np.full(len(xy), -120.0)])
    net.buffers = np.asarray(buffers, float)
    net.rates = np.asarray(rates if rates is not None else [3.0] * len(xy), float)
    return net


def test_an_upload_lasts_ceil_bits_over_rate_then_empties_the_node_and_hands_over():
    net = _network([[50.0, 50.0], [150.0, 150.0], [52.0, 50.0]], [4000.0, 3000.0, 2000.0])
    net.target[:] = [0, 1]
    up = Uploads(net, UplinkConfig(), service_radius_m=6.0, control_timestep_s=1.0)
    up.reset(2)
    # AUV 0 is 3 m (horizontally) from node 0, 20 m up; AUV 1 is far from its node
    true = np.array([[53.0, 50.0, -100.0], [100.0, 100.0, -100.0]])
    ev = up.step(true, true[:, :2])
    assert ev.started == [(0, 0)] and ev.finished == [] and ev.reassigned == []
    rate = float(uplink_rate_bps(math.hypot(3.0, 20.0)))
    assert up.rate_bps[0] == rate
    steps = math.ceil(4000.0 * net.config.bits_per_unit / rate)
    assert up.left_s[0] == steps and up.servicing.tolist() == [True, False]
    for _ in range(steps - 1):
        ev = up.step(true, true[:, :2])
        assert not ev.finished and net.buffers[0] == 4000.0
    ev = up.step(true, true[:, :2])
    assert ev.finished == [0] and ev.transmitted.tolist() == [1.0, 0.0]
    assert net.buffers[0] == 0.0 and not up.servicing[0]
    # the finished AUV gets a new target, never the one AUV 1 holds nor the emptied node
    assert ev.reassigned == [0] and net.target[0] == 2 and net.target[1] == 1


def test_an_auv_without_target_is_offered_one_every_step():
    net = _network([[50.0, 50.0], [150.0, 150.0]], [100.0, 100.0])  # below min_service_units
    up = Uploads(net, UplinkConfig(), service_radius_m=6.0, control_timestep_s=1.0)
    up.reset(2)
    true = np.array([[50.0, 60.0, -100.0], [140.0, 150.0, -100.0]])
    ev = up.step(true, true[:, :2])
    assert ev.reassigned == [0, 1] and net.target.tolist() == [-1, -1]
    net.buffers[1] = 3000.0
    ev = up.step(true, true[:, :2])
    assert net.target.tolist() in ([-1, 1], [1, -1])


def test_the_uplink_rate_falls_with_distance_and_uses_linear_snr():
    r = uplink_rate_bps(np.array([20.0, 50.0, 200.0]))
    assert r[0] > r[1] > r[2] > 0
    cfg = UplinkConfig()
    from usvauv_mj.suite.sensor_network import uplink_snr_db

    snr = uplink_snr_db(50.0, cfg)
    assert r[1] == pytest.approx(cfg.bandwidth_hz * math.log2(1 + 10 ** (snr / 10)), rel=1e-12)
