"""The Internet of Underwater Things: seabed sensor nodes, their buffers and acoustic uplink.

Numbers follow the paper's Table II and its toolkit: 30 nodes uniform on the seabed in
[10, 190]^2 m, Poisson data generation with per-node rates lambda in {3, 5, 8, 12} units per
step, buffers of 5000 units with an initial fill U[0, 1000), a full buffer being 2 Mbit
(400 bit per unit). Everything random is drawn from the task's ``RandomState``.

The node -> AUV uplink rate is Shannon's ``B log2(1 + SNR)`` with the SNR in *linear* units,
``10^(SNR_dB / 10)`` (the toolkit's ``10^SNR_dB`` made every rate 10x too high), and
``SNR_dB = SL - TL(d, f) - (NL(f) + 10 log10 B)`` from Thorp absorption, spherical spreading and
the Wenz/Stojanovic ambient noise (turbulence, shipping, wind, thermal) of
:mod:`usvauv_mj.sensing.acoustics` (Stojanovic 2007; Urick 1983).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from usvauv_mj.domain import DOMAIN
from usvauv_mj.sensing import ambient_noise_psd_db, transmission_loss_db
from usvauv_mj.suite.poisson import PoissonDraws
from usvauv_mj.validate import GOT, constrained, in_range, positive, validate_fields

__all__ = ["UplinkConfig", "NetworkConfig", "SensorNetwork", "Uploads", "ServiceEvents",
           "uplink_rate_bps", "uplink_snr_db"]


@dataclass(frozen=True)
class UplinkConfig:
    """Acoustic modem of a sensor node (our choice of a mid-frequency band, documented)."""

    frequency_hz: float = positive(26e3, message=GOT)
    """Carrier (Hz): a 21-31 kHz band, clear of the 12-18 kHz USBL channels."""
    bandwidth_hz: float = positive(10e3, message=GOT)
    """Occupied bandwidth B (Hz)."""
    source_level_db: float = 150.0
    """Source level (dB re 1 uPa at 1 m): a low-power setting of a small modem."""
    spreading_factor: float = positive(2.0, message=GOT)
    """Spherical spreading (Urick 1983)."""
    shipping_activity: float = in_range(0.0, 1.0, 0.5, message=GOT)
    """Stojanovic 2007 shipping factor s in [0, 1]."""
    wind_speed_m_s: float = 8.0
    """Wind speed for the noise model (m/s); the extreme sea's surface."""

    def __post_init__(self) -> None:
        validate_fields(self)


def uplink_snr_db(distance_m, cfg: UplinkConfig = UplinkConfig()) -> np.ndarray:
    """SNR (dB) of a node's transmission received at ``distance_m`` (sonar equation)."""
    noise = ambient_noise_psd_db(cfg.frequency_hz, cfg.shipping_activity, cfg.wind_speed_m_s)
    n_db = noise + 10.0 * math.log10(cfg.bandwidth_hz)
    tl = transmission_loss_db(np.asarray(distance_m, float), cfg.frequency_hz,
                              cfg.spreading_factor)
    return cfg.source_level_db - tl - n_db


def uplink_rate_bps(distance_m, cfg: UplinkConfig = UplinkConfig()) -> np.ndarray:
    """Shannon rate ``B log2(1 + 10^(SNR_dB/10))`` (bit/s) at ``distance_m``."""
    return cfg.bandwidth_hz * np.log2(1.0 + 10.0 ** (uplink_snr_db(distance_m, cfg) / 10.0))


@dataclass(frozen=True)
class NetworkConfig:
    """The sensor field (paper Table II)."""

    n_nodes: int = constrained(30, ge=1, message=GOT, expected="an integer >= 1")
    area_min_m: float = 10.0
    """Nodes lie in [area_min_m, area_max_m]^2 (m): 10 m inside the area's edges
    (paper Table II)."""
    area_max_m: float = DOMAIN.x_m - 10.0
    seabed_z_m: float = DOMAIN.seabed_z_m
    rates_per_step: tuple[float, ...] = (3.0, 5.0, 8.0, 12.0)
    capacity_units: float = positive(5000.0, message=GOT)
    initial_fill_max_units: float = 1000.0
    bits_per_unit: float = 2e6 / 5000.0
    """A full buffer is 2 Mbit (paper Table II)."""
    min_service_units: float = 250.0
    """A node is worth a visit only with at least this much data (5 % of a buffer): without
    a floor, an AUV would be handed back the node it just emptied and 'serve' it again every
    few seconds for the transmission bonus."""

    def __post_init__(self) -> None:
        validate_fields(self)  # the types, then n_nodes and capacity_units in range
        if not self.area_min_m < self.area_max_m:
            raise ValueError(f"area_min_m {self.area_min_m} must be < area_max_m {self.area_max_m}")
        if not self.rates_per_step or min(self.rates_per_step) < 0:
            raise ValueError(f"rates_per_step must be non-negative, got {self.rates_per_step}")


class SensorNetwork:
    """Node positions, data rates, buffers and which AUV targets which node."""

    def __init__(self, config: NetworkConfig | None = None) -> None:
        self.config = config or NetworkConfig()
        self._draws: PoissonDraws | None = None  # of the current rates

    def reset(self, random: np.random.RandomState, n_auvs: int) -> None:
        c = self.config
        n = c.n_nodes
        self.xy = random.uniform(c.area_min_m, c.area_max_m, size=(n, 2))
        self.positions = np.column_stack([self.xy, np.full(n, c.seabed_z_m)])
        self.rates = random.choice(np.asarray(c.rates_per_step), size=n)
        self.buffers = random.uniform(0.0, c.initial_fill_max_units, size=n)
        self.lost_units = 0.0
        self.target = np.full(n_auvs, -1, dtype=int)

    @property
    def n_full(self) -> int:
        """N_DO: nodes whose buffers are full."""
        return int(np.count_nonzero(self.buffers >= self.config.capacity_units))

    def generate(self, random: np.random.RandomState) -> None:
        """One step of Poisson data generation; what a full buffer cannot hold is lost.

        The draws are ``random.poisson(self.rates)``'s, bit for bit
        (:class:`~usvauv_mj.suite.poisson.PoissonDraws`)."""
        rates, draws = self.rates, self._draws
        if draws is None or draws.lam is not rates:
            draws = self._draws = PoissonDraws(rates)
            self._drawn = np.empty(np.shape(rates), dtype=np.int64)
        self.buffers = self.buffers + draws.draw(random, self._drawn)
        cap = self.config.capacity_units
        if not self.buffers.max() > cap:
            return  # nothing over: no loss to add (0.0), no buffer to clip
        over = self.buffers - cap
        self.lost_units += float(over[over > 0].sum())
        np.minimum(self.buffers, cap, out=self.buffers)

    def priority(self, auv_xy: np.ndarray) -> np.ndarray:
        """Score (n_auvs, n_nodes) of each node for each AUV; higher is better.

        ``fill + urgency - 2 distance / diagonal``: fill = buffer / capacity (data value),
        urgency = exp(-t_full / 200 steps) with t_full the steps until the buffer is full at
        its rate (urgent nodes score up to 1 more), and the horizontal distance normalised by
        the area's diagonal (near nodes first).
        """
        c = self.config
        fill = self.buffers / c.capacity_units
        with np.errstate(divide="ignore"):
            t_full = np.where(self.rates > 0, (c.capacity_units - self.buffers) / self.rates,
                              np.inf)
        urgency = np.exp(-t_full / 200.0)
        diag = math.hypot(c.area_max_m - c.area_min_m, c.area_max_m - c.area_min_m)
        dist = np.linalg.norm(auv_xy[:, None, :] - self.xy[None], axis=-1)
        return (fill + urgency)[None, :] - 2.0 * dist / diag

    def assign(self, auv_xy: np.ndarray, which: np.ndarray) -> None:
        """Gives each AUV in ``which`` a new target by priority; no node serves two AUVs.

        Greedy on the whole score matrix: the best (AUV, node) pair first, then the best of
        what remains, so the AUV with the most valuable option chooses first. Nodes holding
        less than ``min_service_units`` are not eligible; an AUV left without an eligible
        node gets target -1 and is offered one again at the next step.
        """
        which = [int(k) for k in np.atleast_1d(which)]
        if not which:
            return
        self.target[which] = -1
        score = self.priority(np.asarray(auv_xy, float))
        taken = self.target[self.target >= 0]
        score[:, taken] = -np.inf
        score[:, self.buffers < self.config.min_service_units] = -np.inf
        pending = set(which)
        while pending:
            rows = sorted(pending)
            sub = score[rows]
            if not np.isfinite(sub).any():
                break  # fewer free nodes than AUVs
            r, node = np.unravel_index(np.argmax(sub), sub.shape)
            k = rows[r]
            self.target[k] = node
            score[:, node] = -np.inf
            pending.discard(k)


class ServiceEvents(NamedTuple):
    """What one step of :meth:`Uploads.step` did."""

    transmitted: np.ndarray
    """I_TL (N,): 1.0 for an AUV whose upload finished this step."""
    finished: list[int]
    """AUVs whose upload finished (the node's buffer is emptied), in AUV order."""
    started: list[tuple[int, int]]
    """(AUV, node) pairs that began hovering over their target this step."""
    reassigned: list[int]
    """AUVs handed a new target (or none) this step: the finished ones, then the idle ones."""


class Uploads:
    """The upload protocol between the AUVs and the sensor network.

    An AUV that comes within ``service_radius_m`` (horizontally) of its target node starts an
    upload at the acoustic rate of that distance (:func:`uplink_rate_bps`) and hovers for
    ``ceil(bits / rate)`` control steps (at least one); then the node's buffer is emptied and
    the AUV gets a new target, as does every AUV that had none.

    Args:
        network: the sensor field.
        uplink: the nodes' modem.
        service_radius_m: R_dc (m).
        control_timestep_s: one step (s).
    """

    def __init__(self, network: SensorNetwork, uplink: UplinkConfig, service_radius_m: float,
                 control_timestep_s: float) -> None:
        self.network = network
        self.uplink = uplink
        self.service_radius_m = float(service_radius_m)
        self.dt_s = float(control_timestep_s)
        self.reset(0)

    def reset(self, n_auvs: int) -> None:
        """No AUV uploading."""
        self.servicing = np.zeros(n_auvs, dtype=bool)
        """Whether AUV k hovers over its target uploading (N,)."""
        self.left_s = np.zeros(n_auvs)
        """Upload time left (s) (N,)."""
        self.rate_bps = np.zeros(n_auvs)
        """Rate of AUV k's current or last upload (bit/s) (N,)."""

    def step(self, true_positions_m: np.ndarray, estimate_xy_m: np.ndarray) -> ServiceEvents:
        """One control step of every upload, then the target hand-overs.

        Args:
            true_positions_m: true AUV positions (N, 3) (m): the acoustic link is physical.
            estimate_xy_m: estimated horizontal positions (N, 2) (m): new targets are picked
                from what the AUVs know of where they are.
        """
        net, dt = self.network, self.dt_s
        n = len(self.servicing)
        transmitted = np.zeros(n)
        finished: list[int] = []
        started: list[tuple[int, int]] = []
        for k in range(n):
            node = net.target[k]
            if node < 0:
                continue
            if self.servicing[k]:
                self.left_s[k] -= dt
                if self.left_s[k] <= 1e-9:
                    self.servicing[k] = False
                    net.buffers[node] = 0.0
                    transmitted[k] = 1.0
                    finished.append(k)
            elif np.hypot(*(true_positions_m[k, :2] - net.xy[node])) < self.service_radius_m:
                dist = np.linalg.norm(true_positions_m[k] - net.positions[node])
                rate = float(uplink_rate_bps(dist, self.uplink))
                bits = net.buffers[node] * net.config.bits_per_unit
                self.servicing[k] = True
                self.rate_bps[k] = rate
                self.left_s[k] = max(dt, math.ceil(bits / rate / dt) * dt)
                started.append((k, int(node)))
        idle = [k for k in range(n) if net.target[k] < 0 and k not in finished]
        reassigned = finished + idle
        if reassigned:
            net.assign(estimate_xy_m, np.array(reassigned))
        return ServiceEvents(transmitted, finished, started, reassigned)
