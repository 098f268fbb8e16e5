"""The typed per-step record the data-collection task emits: everything a consumer (the MCAP
logger, an analysis, a test) reads of a step, so that none of them reads task internals."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from usvauv_mj.sensing.usbl import UsblMeasurement
from usvauv_mj.suite.metrics import MetricsSnapshot

__all__ = ["StepRecord"]


@dataclass(frozen=True, eq=False)
class StepRecord:
    """One control step of the task (step 0: the state after the reset). A record stays what
    it was when the task emitted it: the task never writes into an array it has handed over.
    Treat the arrays as read-only."""

    step: int
    """Control steps since the reset."""
    t_s: float
    """Simulated time (s)."""
    auv_true_m: np.ndarray
    """True AUV positions (N, 3) (m, world)."""
    estimate_m: np.ndarray
    """USBL/EKF position estimates (N, 3) (m, world; NaN: none yet)."""
    velocity_estimate_m_s: np.ndarray
    """DVL/EKF velocity estimates (N, 3) (m/s, world)."""
    heading_estimate_rad: np.ndarray
    """AHRS headings (N,) (rad)."""
    usbl: UsblMeasurement
    """The step's USBL ping."""
    gps_m: np.ndarray
    """The USV's GNSS fix (3,) (m, world)."""
    fix_m: np.ndarray
    """The ping's raw USBL fixes (N, 3) (m, world; NaN: not detected)."""
    commanded: np.ndarray
    """Commanded speed (m/s) and heading (rad) of the last action (N, 2)."""
    planner: str
    """The USV planner's name."""
    waypoint_m: np.ndarray | None
    """The USV's current waypoint (2,) (m, world)."""
    criterion_value: float
    """The planner's criterion at that waypoint (NaN: none)."""
    node_positions_m: np.ndarray
    """Sensor node positions (n_nodes, 3) (m, world); drawn at the reset, fixed in an episode."""
    node_rates_per_step: np.ndarray
    """Data rate of every node (n_nodes,) (units per step); fixed in an episode."""
    buffers_units: np.ndarray
    """Fill of every node's buffer (n_nodes,) (units)."""
    n_full: int
    """N_DO: nodes with a full buffer."""
    target: np.ndarray
    """Target node of each AUV (N,) (-1: none)."""
    servicing: np.ndarray
    """Whether each AUV hovers uploading (N,) bool."""
    service_rate_bps: np.ndarray
    """Rate of each AUV's current or last upload (N,) (bit/s)."""
    reward: np.ndarray
    """The step's reward (N,) (zeros at the reset)."""
    reward_terms: dict
    """Every reward term (N,) by name (``usvauv_mj.suite.reward.REWARD_TERMS``)."""
    failure: str | None
    """Why the episode ended (None: it goes on)."""
    metrics_snapshot: MetricsSnapshot
    """The episode's metric accumulators at this step (read :attr:`metrics`)."""

    @classmethod
    def from_fields(cls, fields: dict) -> StepRecord:
        """``StepRecord(**fields)``, the task's per-step path: with every field given, the
        record is made without the frozen dataclass's ``object.__setattr__`` per field, most
        of the constructor's cost; anything else (a subclass, a wrong set of fields) goes
        through the constructor (and its checks and ``TypeError``)."""
        if cls is StepRecord and fields.keys() == _FIELD_NAMES:
            record = object.__new__(cls)
            record.__dict__.update(fields)
            return record
        return cls(**fields)

    @property
    def metrics(self) -> dict:
        """The episode metrics so far (``usvauv_mj.suite.metrics.METRIC_KEYS``), computed
        when first read."""
        return self.metrics_snapshot.as_dict()


_FIELD_NAMES = frozenset(f.name for f in dataclasses.fields(StepRecord))
