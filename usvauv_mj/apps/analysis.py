"""Offline analysis of MCAP logs: the metrics table and the paper's figures.

``usvauv-mj analyze RUN.mcap [more.mcap ...] --out DIR`` writes

* ``metrics.md`` and ``metrics.csv``: one row per log, every metric **recomputed from the
  logged raw data** (positions, estimates, energies, reward terms, service rates), not copied
  from the logged metrics: the task's own numbers are compared with them and a mismatch is
  reported;
* ``trajectories.png``: AUV and USV tracks over the sea field at the AUVs' depth (paper
  Fig. 10);
* ``positioning_error.png``: USBL positioning error against time, one line per log labelled
  by its USV planner (paper Fig. 11);
* ``fim_criterion.png``: the FIM criterion of the USV's plans against time (paper Fig. 8);
* ``node_buffers.png``: the sensor nodes' buffers over time, with the service events.

A truncated log gives the metrics of the steps it holds, marked partial; a missing channel
skips what needs it; either way :attr:`AnalysisReport.notes` says what was missing.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usvauv_mj.domain import DOMAIN, MAX_AUVS
from usvauv_mj.logging.reader import LogError, RunLog, read_log
from usvauv_mj.logging.schemas import METRIC_KEYS
from usvauv_mj.safeio import OutputGuard, atomic_write
from usvauv_mj.suite.metrics import EpisodeMetrics

__all__ = [
    "AnalysisError",
    "LogSummary",
    "AnalysisReport",
    "recompute_metrics",
    "summarize",
    "metrics_rows",
    "format_metrics_table",
    "format_terminal_table",
    "TERMINAL_LEGEND",
    "write_metrics",
    "plot_trajectories",
    "plot_positioning_error",
    "plot_criterion",
    "plot_buffers",
    "make_figures",
    "analyze",
]

#: Relative tolerance between recomputed and logged metrics (EC sums energy differences in
#: the same order as the task, so everything agrees to round-off).
METRIC_RTOL = 1e-9


class AnalysisError(ValueError):
    """Nothing could be analysed (no readable log, or no step in any log)."""


@dataclass
class LogSummary:
    """One log, summarised.

    Attributes:
        path: the log file.
        label: a short name for legends (planner, policy, seed where they differ).
        planner, policy, sea: from the log's metadata ("?" if unknown).
        seed: the task seed, or None.
        n_auvs: number of AUVs.
        steps: control steps the log holds.
        expected_steps: the episode length the run was configured with, or None.
        complete: the log was closed by its writer.
        metrics: recomputed from the raw data (keys of ``episode_metrics()``).
        logged_metrics: the task's own metrics as logged (the last ``/task/metrics`` or the
            ``episode_end`` record), or None.
        failure: the episode's failure message, or None.
        notes: what was missing or inconsistent, in words.
    """

    path: Path
    label: str = ""
    planner: str = "?"
    policy: str = "?"
    sea: str = "?"
    seed: int | None = None
    n_auvs: int = 0
    steps: int = 0
    expected_steps: int | None = None
    complete: bool = False
    metrics: dict = field(default_factory=dict)
    logged_metrics: dict | None = None
    failure: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def partial(self) -> bool:
        """The log holds fewer steps than the run was configured for, or was not closed."""
        return (not self.complete) or (self.expected_steps is not None
                                       and self.steps < self.expected_steps
                                       and self.failure is None)


@dataclass
class AnalysisReport:
    """What :func:`analyze` produced."""

    summaries: list[LogSummary]
    files: list[Path]
    notes: list[str]
    table: str
    """The Markdown table of ``metrics.md``."""
    terminal_table: str = ""
    """The same, at most 80 columns, with the metrics' legend (:func:`format_terminal_table`)."""


# -- data extraction --------------------------------------------------------------------------
def _arr(x) -> np.ndarray:
    """JSON arrays (null = NaN) to a float array."""
    if isinstance(x, list):
        return np.array([_arr(v) for v in x], dtype=np.float64) if x and isinstance(
            x[0], list) else np.array([np.nan if v is None else v for v in x], dtype=np.float64)
    return np.asarray(np.nan if x is None else x, dtype=np.float64)


def _by_step(log: RunLog, topic: str) -> dict[int, dict]:
    """The messages of ``topic`` by their ``step`` (messages without an integer step, or
    not objects, are left out: :func:`recompute_metrics` then reports the step missing)."""
    out = {}
    for m in log.topic(topic):
        step = m.get("step") if isinstance(m, dict) else None
        if isinstance(step, int) and not isinstance(step, bool):
            out[step] = m
    return out


def _field(log: RunLog, topic: str, step: int, msg: dict, path: str,
           shape: tuple | None = None) -> np.ndarray:
    """The numbers at ``path`` (``auv.position_m``) of a message, as a float array.

    Raises:
        AnalysisError: missing, not numbers, or not of ``shape``; names the file, the topic,
            the step and the field.
    """
    v = msg
    try:
        for key in path.split("."):
            v = v[key]
        a = _arr(v)
    except (KeyError, TypeError, ValueError, IndexError):
        raise AnalysisError(f"{log.path}: {topic} step {step}: field {path} is missing or "
                            f"not numbers ({str(v)[:60]})") from None
    if shape is not None and a.shape != shape:
        raise AnalysisError(f"{log.path}: {topic} step {step}: field {path} has shape "
                            f"{a.shape}; expected {shape}")
    return a


def _config_number(log: RunLog, cfg: dict, key: str, default: float, lo: float,
                   hi: float) -> float:
    """``task_config[key]`` of the log's start record as a number in [lo, hi]."""
    v = cfg.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not (
            math.isfinite(v) and lo <= v <= hi):
        raise AnalysisError(f"{log.path}: usvauv_mj.task_config.{key} = {v!r}; expected a "
                            f"number in {lo:g}..{hi:g}")
    return float(v)


def _task_config(log: RunLog) -> dict:
    cfg = log.start.get("task_config", {})
    if not isinstance(cfg, dict):
        raise AnalysisError(f"{log.path}: usvauv_mj.task_config = {str(cfg)[:60]}; expected "
                            "an object")
    return cfg


def _common_steps(log: RunLog, topics: Sequence[str]) -> list[int]:
    """Step indices present in every topic, from 0 up to the first gap."""
    sets = [set(_by_step(log, t)) for t in topics]
    common = set.intersection(*sets) if sets else set()
    out, k = [], 0
    while k in common:
        out.append(k)
        k += 1
    return out


def recompute_metrics(log: RunLog) -> tuple[dict, int, list[str]]:
    """The episode metrics from the logged raw data, the way the task computes them.

    Uses ``/vehicles`` (true positions, cumulative energies), ``/localisation`` (estimates)
    and ``/task`` (reward, reward terms, service rates), step by step from the reset.

    Returns:
        (metrics, steps, notes): the metrics dict (keys of ``episode_metrics()``), the number
        of steps used, and what was missing.

    Raises:
        AnalysisError: the log lacks the reset state or one of those channels.
    """
    notes: list[str] = []
    need = ("/vehicles", "/localisation", "/task")
    missing = [t for t in need if not log.messages.get(t)]
    if missing:
        raise AnalysisError(f"{log.path}: no messages on {', '.join(missing)}; cannot "
                            f"compute the metrics")
    steps = _common_steps(log, need)
    if not steps:
        raise AnalysisError(f"{log.path}: the reset state (step 0) is missing")
    veh, loc, task = (_by_step(log, t) for t in need)
    cfg = _task_config(log)
    dt = _config_number(log, cfg, "control_timestep_s",
                        log.start.get("control_timestep_s", 1.0), 1e-6, 1e6)
    collision_m = _config_number(log, cfg, "collision_distance_m", 5.0, 0.0, 1e6)
    pos0 = _field(log, "/vehicles", 0, veh[0], "auv.position_m")
    n = len(pos0) if pos0.ndim == 2 else 0
    if not (1 <= n <= MAX_AUVS) or pos0.shape != (n, 3):
        raise AnalysisError(f"{log.path}: /vehicles step 0: field auv.position_m has shape "
                            f"{pos0.shape}; expected (N, 3), N = 1..4")
    acc = EpisodeMetrics(n, dt, collision_m)  # the task's own accumulator
    prev_pos, prev_e = pos0, _field(log, "/vehicles", 0, veh[0], "auv.energy_j", (n,))
    for s in steps[1:]:
        pos = _field(log, "/vehicles", s, veh[s], "auv.position_m", (n, 3))
        e = _field(log, "/vehicles", s, veh[s], "auv.energy_j", (n,))
        t = task[s]
        sent = _field(log, "/task", s, t, "reward_terms.transmission", (n,)) > 0
        rate = _field(log, "/task", s, t, "service_rate_bps", (n,))
        for k in np.flatnonzero(sent):
            acc.add_service(float(rate[k]))
        acc.add_step(positions_m=pos, prev_positions_m=prev_pos, energy_j=e - prev_e,
                     reward=_field(log, "/task", s, t, "reward", (n,)),
                     estimate_m=_field(log, "/localisation", s, loc[s], "estimate_m", (n, 3)))
        prev_pos, prev_e = pos, e
    m = len(steps) - 1
    metrics = acc.as_dict()
    metrics["positioning_error_m"] = [None if not math.isfinite(v) else float(v)
                                      for v in metrics["positioning_error_m"]]
    last = max(max(_by_step(log, t)) for t in need)
    if last > steps[-1]:
        notes.append(f"steps {steps[-1] + 1}..{last} are incomplete in the log and were left "
                     f"out")
    return metrics, m, notes


def _close(a, b) -> bool:
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if a is None or b is None:
        return a is None and b is None
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= METRIC_RTOL * max(1.0, abs(a), abs(b))


def summarize(log: RunLog) -> LogSummary:
    """Recomputes a log's metrics and checks them against the task's own.

    Raises:
        AnalysisError: the log lacks what the metrics need.
    """
    start = log.start
    cfg = _task_config(log)
    n_auvs = cfg.get("n_auvs", 0)
    if isinstance(n_auvs, bool) or not isinstance(n_auvs, int) or not 0 <= n_auvs <= MAX_AUVS:
        raise AnalysisError(f"{log.path}: usvauv_mj.task_config.n_auvs = {n_auvs!r}; "
                            "expected an integer 1..4")
    policy = start.get("policy", "?")
    if isinstance(policy, dict):
        policy = policy.get("name", "?")
    planner = str(cfg.get("usv_planner", "?"))
    kw = cfg.get("planner_kwargs")
    if planner == "fim" and isinstance(kw, dict) and kw.get("criterion"):
        planner = f"fim ({kw['criterion']})"  # e.g. Table V's rows, one per criterion
    sea = cfg.get("sea", "?")
    sea = sea if isinstance(sea, str) else "custom"  # a whole SeaConfig (a dict in the log)
    if start.get("sea_parameters"):  # set or drawn over the preset
        sea = f"{sea} ({', '.join(f'{k} {v:.3g}' for k, v in start['sea_parameters'].items())})"
    s = LogSummary(path=log.path, planner=planner,
                   policy=str(policy), sea=sea,
                   seed=start.get("task_seed", start.get("seed")),
                   n_auvs=n_auvs, expected_steps=cfg.get("episode_steps"),
                   complete=log.complete)
    s.notes.extend(log.problems)
    s.metrics, s.steps, notes = recompute_metrics(log)
    s.notes.extend(notes)
    end = log.end
    by_step = _by_step(log, "/task/metrics")
    if end is not None and isinstance(end.get("metrics"), dict):
        s.logged_metrics = end["metrics"]
        s.failure = end.get("failure")
    elif s.steps in by_step:
        s.logged_metrics = {k: by_step[s.steps][k] for k in METRIC_KEYS if k in by_step[s.steps]}
    if s.failure is None:
        t = _by_step(log, "/task").get(s.steps)
        if t is not None:
            s.failure = t.get("failure")
    if s.logged_metrics is not None and int(s.logged_metrics.get("steps", -1)) == s.steps:
        bad = [k for k in METRIC_KEYS if k in s.logged_metrics
               and not _close(s.metrics[k], s.logged_metrics[k])]
        if bad:
            s.notes.append("recomputed metrics differ from the logged ones: " + ", ".join(
                f"{k} {s.metrics[k]} vs {s.logged_metrics[k]}" for k in bad))
    if s.partial:
        exp = f" of {s.expected_steps}" if s.expected_steps else ""
        s.notes.append(f"partial: the metrics cover {s.steps}{exp} steps")
    if s.n_auvs == 0:
        s.n_auvs = len(s.metrics["trajectory_length_m"])
    return s


def _labels(summaries: list[LogSummary]) -> None:
    """Planner as the label; policy, sea, N and seed added where the logs differ in them."""
    def differ(attr):
        return len({getattr(s, attr) for s in summaries}) > 1

    keys = [(s.planner, s.policy, s.sea, s.n_auvs) for s in summaries]
    with_seed = differ("seed") and len(set(keys)) < len(keys)
    for s in summaries:
        parts = [s.planner]
        parts += [str(getattr(s, a)) for a in ("policy", "sea") if differ(a)]
        if differ("n_auvs"):
            parts.append(f"N={s.n_auvs}")
        if with_seed:
            parts.append(f"seed {s.seed}")
        s.label = " / ".join(parts)
    seen: dict[str, int] = {}
    for s in summaries:  # still equal (e.g. the same file twice): number them
        seen[s.label] = seen.get(s.label, 0) + 1
        if seen[s.label] > 1:
            s.label = f"{s.label} #{seen[s.label]}"


# -- the table ---------------------------------------------------------------------------------
_COLUMNS = (("log", "log"), ("planner", "planner"), ("policy", "policy"), ("sea", "sea"),
            ("N", "N"), ("seed", "seed"), ("steps", "steps"), ("SDR_Mbps", "SDR (Mbps)"),
            ("EC_W", "EC (W)"), ("ARPT", "ARPT"), ("SSN", "SSN"),
            ("trajectory_length_m", "trajectory (m)"), ("collisions", "collisions"),
            ("border_violations", "border"), ("positioning_error_m", "pos. error (m)"),
            ("status", "status"))


def metrics_rows(entries: Sequence[LogSummary | dict]) -> list[dict]:
    """Rows of the metrics table.

    Args:
        entries: :class:`LogSummary` objects, or dicts with ``metrics`` and optionally
            ``log``, ``planner``, ``policy``, ``sea``, ``seed``, ``status``.

    Returns:
        One dict per entry, keyed by the table's column keys (values unformatted).
    """
    rows = []
    names = [e.path.name for e in entries if isinstance(e, LogSummary)]
    for e in entries:
        if isinstance(e, LogSummary):
            name = e.path.name
            if names.count(name) > 1:  # e.g. episode_000.mcap of several runs
                name = f"{e.path.parent.name}/{name}"
            status = "complete"
            if e.failure:
                status = f"failed: {e.failure}"
            elif e.partial:
                status = "partial"
            e = {"log": name, "planner": e.planner, "policy": e.policy, "sea": e.sea,
                 "seed": e.seed, "status": status, "metrics": e.metrics, "N": e.n_auvs}
        m = e["metrics"]
        row = {k: e.get(k, "") for k, _ in _COLUMNS if k not in m}
        row.update({k: m[k] for k in METRIC_KEYS})
        if not row.get("N"):
            row["N"] = len(m["trajectory_length_m"])
        rows.append(row)
    return rows


def _fmt(key: str, v) -> str:
    if v is None:
        return "-"
    if isinstance(v, list):
        return " / ".join(_fmt(key, x) for x in v)
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        if key in ("SDR_Mbps", "positioning_error_m"):
            return f"{v:.3f}"
        return f"{v:.1f}" if key in ("EC_W", "trajectory_length_m") else f"{v:.2f}"
    return str(v)


def format_metrics_table(rows: list[dict]) -> str:
    """A Markdown table of :func:`metrics_rows` (per-AUV values joined by a slash)."""
    cols = [(k, h) for k, h in _COLUMNS if any(str(r.get(k, "")) != "" for r in rows)]
    lines = ["| " + " | ".join(h for _, h in cols) + " |",
             "|" + "|".join("---" if k in ("log", "planner", "policy", "sea", "status")
                            else "---:" for k, _ in cols) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(k, r.get(k)).replace("|", "/") for k, _ in cols)
                     + " |")
    return "\n".join(lines)


#: The terminal table's metric columns: (key, header, format of the value).
_TERMINAL_METRICS = (("SDR_Mbps", "SDR", ".3f"), ("EC_W", "EC", ".1f"), ("ARPT", "ARPT", ".2f"),
                     ("SSN", "SSN", "d"), ("positioning_error_m", "err", ".3f"))
TERMINAL_LEGEND = (
    "SDR: sum data rate of the uploads (Mbps); EC: mean electrical power of an AUV (W); "
    "ARPT: average reward per time step, summed over the AUVs; SSN: serviced sensor nodes "
    "(uploads); err: USBL/EKF positioning error, mean over the AUVs (m). Per-AUV values and "
    "every column: metrics.md.")
"""The legend printed under :func:`format_terminal_table`."""


def _cell(key: str, fmt: str, v) -> str:
    if isinstance(v, list):  # per AUV: their mean
        vals = [float(x) for x in v if x is not None and math.isfinite(float(x))]
        v = sum(vals) / len(vals) if vals else None
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return format(int(v), fmt) if fmt == "d" else format(float(v), fmt)


def _short_names(logs: list[str]) -> list[str]:
    """Each log's path cut to its last components, as few as keep the names distinct."""
    parts = [Path(p).parts or ("",) for p in logs]
    depth = 1
    while True:
        names = ["/".join(p[-depth:]) for p in parts]
        if len(set(names)) == len(names) or depth >= max(len(p) for p in parts):
            return names
        depth += 1


def format_terminal_table(rows: list[dict], width: int = 80) -> str:
    """The metrics table for a terminal: at most ``width`` columns, the metrics spelled out
    in a legend below (:data:`TERMINAL_LEGEND`), failures in footnotes.

    The first column names the log (the end of its path); planner, policy, sea, N and seed get
    a column only where the rows differ in them (the same for all: one line above the
    table); per-AUV values are averaged (``metrics.md`` has them all). Text cells that do not
    fit are shortened with ``~``.

    Args:
        rows: :func:`metrics_rows`.
        width: the terminal's width (characters), >= 40.

    Returns:
        The table, its legend and footnotes, lines joined by newlines.
    """
    import textwrap

    if not rows:
        return "(no episodes)"
    width = max(40, int(width))
    same, vary = _constant_and_varying(rows)
    body, notes = _terminal_body(rows, vary)
    heads = (["log"] + [h for _, h in vary] + ["steps"] + [h for _, h, _ in _TERMINAL_METRICS]
             + ["status"])
    text_cols = [0] + [1 + j for j, (k, _) in enumerate(vary) if k in ("planner", "policy",
                                                                        "sea")]
    widths = [max(len(h), *(len(c[i]) for c in body)) for i, h in enumerate(heads)]
    gap = _fit_widths(widths, text_cols, width)

    def line(cells) -> str:
        return _terminal_line(cells, widths, text_cols, gap)

    lines = []
    if same:
        lines += textwrap.wrap(", ".join(same), width)
    lines += [line(heads), line(["-" * w for w in widths])]
    lines += [line(c) for c in body]
    for n in notes:  # a failure's reason in full, wrapped
        lines += textwrap.wrap(n, width, subsequent_indent="  ")
    lines += textwrap.wrap(TERMINAL_LEGEND, width)
    return "\n".join(lines)


def _constant_and_varying(rows: list[dict]) -> tuple[list[str], list[tuple[str, str]]]:
    """Of planner, policy, sea, N and seed: ``"name value"`` of those the same in every row,
    and ``(key, heading)`` of those that vary (the table's columns); those no row has are in
    neither."""
    same, vary = [], []
    for key, head in (("planner", "planner"), ("policy", "policy"), ("sea", "sea"),
                      ("N", "N"), ("seed", "seed")):
        values = {str(r.get(key, "")) for r in rows}
        if values == {""}:
            continue
        if len(values) == 1:
            same.append(f"{head} {values.pop()}")
        else:
            vary.append((key, head))
    return same, vary


def _terminal_body(rows: list[dict], vary: list[tuple[str, str]]
                   ) -> tuple[list[list[str]], list[str]]:
    """The table's cells, row by row, and a footnote per failed episode (its status
    ``failed*`` in the table)."""
    notes, body = [], []
    for r, name in zip(rows, _short_names([str(r.get("log", "")) for r in rows]),
                       strict=True):
        status = str(r.get("status", ""))
        if status.startswith("failed"):
            notes.append(f"* {name}: {status}")
            status = "failed*"
        elif status == "complete":
            status = "ok"
        cells = [name] + [str(r.get(k, "")) for k, _ in vary] + [str(r.get("steps", ""))]
        cells += [_cell(k, f, r.get(k)) for k, _, f in _TERMINAL_METRICS] + [status]
        body.append(cells)
    return body, notes


def _fit_widths(widths: list[int], text_cols: list[int], width: int) -> int:
    """Narrows the table to ``width`` characters if it can: first a gap of 1 between the
    columns instead of 2, then the widest text column shortened (``widths`` in place, none
    below 6); returns the gap."""
    gap = 2

    def total() -> int:
        return sum(widths) + gap * (len(widths) - 1)

    if total() > width:  # first closer columns, then shorter text
        gap = 1
    while total() > width:  # shorten the widest text column
        i = max(text_cols, key=lambda j: (widths[j], j == 0))
        if widths[i] <= 6:
            break
        widths[i] -= 1
    return gap


def _fit(text: str, w: int, tail: bool = False) -> str:
    """``text`` in ``w`` characters: cut with ``~`` at its end (``tail``: at its start)."""
    if len(text) <= w:
        return text
    return "~" + text[len(text) - w + 1:] if tail else text[: w - 1] + "~"


def _terminal_line(cells: list[str], widths: list[int], text_cols: list[int], gap: int) -> str:
    """One line of the table: text columns and the status left-aligned, numbers right."""
    out = []
    for i, (c, w) in enumerate(zip(cells, widths, strict=True)):
        c = _fit(c, w, tail=i == 0)  # a log's path: its end says which
        out.append(c.ljust(w) if i in text_cols or i == len(cells) - 1 else c.rjust(w))
    return (" " * gap).join(out).rstrip()


def write_metrics(rows: list[dict], out_dir: str | os.PathLike,
                  guard: OutputGuard | None = None) -> list[Path]:
    """Writes ``metrics.md`` and ``metrics.csv`` (per-AUV values as ``a;b`` in the CSV),
    each atomically.

    Args:
        rows: the table's rows (:func:`metrics_rows`).
        out_dir: the folder.
        guard: the command's :class:`~usvauv_mj.safeio.OutputGuard` of ``out_dir`` (None:
            ``analyze``'s, which refuses to replace files it did not make).

    Returns:
        The two paths.

    Raises:
        OutputError: a file is not the command's to replace, or cannot be written.
    """
    guard = guard or OutputGuard(out_dir, "analyze")
    guard.check(METRICS_FILES)
    md = guard.write_text("metrics.md", "# Episode metrics\n\n" + format_metrics_table(rows)
                          + "\n")
    keys = [k for k, _ in _COLUMNS if any(str(r.get(k, "")) != "" for r in rows)]
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(keys)
    for r in rows:
        w.writerow([";".join("" if x is None else repr(x) for x in v) if isinstance(v, list)
                    else ("" if v is None else v) for v in (r.get(k, "") for k in keys)])
    path = guard.write_text("metrics.csv", buf.getvalue())
    return [md, path]


METRICS_FILES = ("metrics.md", "metrics.csv")
"""The table files :func:`write_metrics` writes."""
FIGURE_FILES = ("trajectories.png", "positioning_error.png", "fim_criterion.png",
                "node_buffers.png")
"""The figures :func:`make_figures` writes."""


def _savefig(fig, path: Path, guard: OutputGuard | None) -> None:
    """Saves and closes ``fig``: through ``guard`` (checked, atomic, recorded) or, without
    one, atomically to ``path``."""
    plt = _plt()
    try:
        if guard is not None:
            guard.save_figure(Path(path).name, fig, dpi=110)
        else:
            with atomic_write(path) as f:
                fig.savefig(f, format=Path(path).suffix.lstrip(".") or "png", dpi=110)
    finally:
        plt.close(fig)


# -- figures -----------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_AUV_COLORS = ("tab:orange", "tab:blue", "tab:purple", "tab:green")


def _grid(n: int, w: float = 6.0, h: float = 5.4):
    plt = _plt()
    cols = 1 if n == 1 else 2
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(w * cols, h * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def _serviced_nodes(lg: RunLog) -> np.ndarray:
    """Indices of the nodes whose buffer was emptied by a service during the log (buffers only
    grow between services, so a drop is one)."""
    msgs = lg.topic("/task")
    if len(msgs) < 2:
        return np.zeros(0, dtype=int)
    buf = np.array([_arr(m["buffers_units"]) for m in msgs])
    with np.errstate(invalid="ignore"):
        dropped = (np.diff(buf, axis=0) < 0).any(axis=0)
    return np.flatnonzero(dropped)


def _zoom_window(auv: np.ndarray, est: np.ndarray, lg: RunLog) -> tuple[int, int, float, float,
                                                                          float]:
    """Where to zoom on AUV 0: (AUV, centre step, x, y, half-width m): its longest service
    (the estimates scatter around a held position), else the middle of the episode; the
    half-width is 25 x the median estimate error there, at least 3 m."""
    k = 0
    serv = [bool(_arr(m["servicing"])[k] > 0) if "servicing" in m else False
            for m in lg.topic("/task")]
    best, run, end = 0, 0, None
    for i, s in enumerate(serv):
        run = run + 1 if s else 0
        if run > best:
            best, end = run, i
    n = len(auv)
    mid = (end - best // 2) if end is not None and best >= 5 else n // 2
    mid = min(max(mid, 0), n - 1)
    lo, hi = max(0, mid - 30), min(n, mid + 31)
    err = np.hypot(*(est[lo:hi, k, :2] - auv[lo:hi, k, :2]).T) if len(est) >= hi else None
    med = float(np.nanmedian(err)) if err is not None and np.isfinite(err).any() else 0.1
    half = max(3.0, 25.0 * med)
    return k, mid, float(auv[mid, k, 0]), float(auv[mid, k, 1]), half


def trajectories_figure(logs: list[RunLog], summaries: list[LogSummary]):
    """The figure of :func:`plot_trajectories` (not saved) and notes, or (None, notes)."""
    notes: list[str] = []
    usable = [(lg, s) for lg, s in zip(logs, summaries, strict=True) if lg.topic("/vehicles")]
    if not usable:
        return None, ["trajectories: no /vehicles messages in any log"]
    plt = _plt()
    n = len(usable)
    fig = plt.figure(figsize=(11.0, 6.4 * n), layout="constrained")
    grid = fig.add_gridspec(n, 2, width_ratios=(1.7, 1.0))
    handles: dict[str, object] = {}
    for row, (lg, s) in enumerate(usable):
        ax = fig.add_subplot(grid[row, 0])
        zax = fig.add_subplot(grid[row, 1])
        if not _draw_current(fig, ax, lg, s):
            notes.append(f"trajectories: {lg.path.name} has no /water/field: drawn without "
                         f"the sea field")
        auv, est = _draw_tracks(ax, zax, lg, s, handles)
        # the zoom: the estimates around AUV 0 where they can be told from the true track
        if len(est) == len(auv) and len(est):
            _draw_zoom(ax, zax, lg, auv, est, handles)
        else:
            zax.set_visible(False)
    handles = _trajectory_legend(handles)
    fig.legend(list(handles.values()), list(handles), loc="outside lower center",
               ncol=min(6, len(handles)), fontsize=8, frameon=False)
    fig.suptitle("Trajectories over the current at the AUVs' depth", fontsize=11)
    return fig, notes


def _draw_current(fig, ax, lg: RunLog, s: LogSummary) -> bool:
    """The current of the log's ``/water/field`` message nearest mid-episode on ``ax`` (speed
    in colour, streamlines, a colour bar); False when the log has none."""
    fields = lg.topic("/water/field")
    if not fields:
        return False
    mid = s.steps / 2
    f = min(fields, key=lambda m: abs(m["step"] - mid))
    x, y = np.asarray(f["x_m"]), np.asarray(f["y_m"])
    u, v = _arr(f["u_m_s"]), _arr(f["v_m_s"])
    speed = np.hypot(u, v)
    im = ax.imshow(speed, origin="lower", extent=(x[0], x[-1], y[0], y[-1]),
                   cmap="Blues", interpolation="bilinear", alpha=0.85)
    ax.streamplot(x, y, u, v, color="0.35", density=1.0, linewidth=0.6, arrowsize=0.7)
    fig.colorbar(im, ax=ax, shrink=0.8, pad=0.02,
                 label=f"current at z = {f['z_m']:.0f} m, t = {f['t_s']:.0f} s (m/s)")
    return True


def _draw_tracks(ax, zax, lg: RunLog, s: LogSummary,
                 handles: dict) -> tuple[np.ndarray, np.ndarray]:
    """The nodes (ringed where serviced), the USV's and the AUVs' tracks (true, and
    estimated dotted) on the map ``ax`` and the zoom ``zax``; the map's limits and title.
    Adds each AUV's legend handle; returns the true AUV positions and their estimates."""
    from matplotlib.lines import Line2D

    veh = lg.topic("/vehicles")
    auv = np.array([_arr(m["auv"]["position_m"]) for m in veh])
    usv = np.array([_arr(m["usv"]["position_m"]) for m in veh])
    est = np.array([_arr(m["estimate_m"]) for m in lg.topic("/localisation")])
    nodes = lg.topic("/task/nodes")
    p = _arr(nodes[0]["positions_m"]) if nodes else np.zeros((0, 3))
    served = _serviced_nodes(lg) if len(p) else np.zeros(0, dtype=int)
    for a in (ax, zax):
        if len(p):
            a.scatter(p[:, 0], p[:, 1], marker="s", s=28, c="tab:red", edgecolors="k",
                      linewidths=0.5, zorder=3)
            if len(served):
                a.scatter(p[served, 0], p[served, 1], marker="o", s=150,
                          facecolors="none", edgecolors="tab:green", linewidths=1.8,
                          zorder=3)
        a.plot(usv[:, 0], usv[:, 1], "k--", lw=1.4, zorder=4)
        a.plot(usv[-1, 0], usv[-1, 1], "k^", ms=9, mec="w", zorder=6)
    for k in range(auv.shape[1]):
        c = _AUV_COLORS[k % 4]
        for a in (ax, zax):
            a.plot(auv[:, k, 0], auv[:, k, 1], color=c, lw=1.6, zorder=4)
            if len(est):
                a.plot(est[:, k, 0], est[:, k, 1], color=c, lw=0.6, ls=":", zorder=4)
            a.plot(auv[0, k, 0], auv[0, k, 1], "o", color=c, mec="k", ms=7, zorder=5)
            a.plot(auv[-1, k, 0], auv[-1, k, 1], "X", color=c, mec="k", ms=8, zorder=5)
        handles.setdefault(f"AUV {k}", Line2D([], [], color=c, lw=1.6))
    _map_limits(ax, np.concatenate([auv[..., :2].reshape(-1, 2), usv[:, :2]]), handles)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    n_nodes = len(p)
    ax.set_title(f"{s.label or s.planner}: {s.sea}, {s.steps} steps" +
                 (" (partial)" if s.partial else "") +
                 (f"; {len(served)} of {n_nodes} nodes serviced" if n_nodes else "") +
                 (f"\nfailed: {s.failure}" if s.failure else ""),
                 fontsize=10)
    return auv, est


def _map_limits(ax, xy: np.ndarray, handles: dict) -> None:
    """The map's limits: the operating area, or, where a track leaves it (a failed episode
    ends with an AUV more than 50 m outside), the area and every track with a margin, the
    area's boundary then drawn and named in the legend."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    xy = xy[np.isfinite(xy).all(axis=1)]
    lo = np.minimum(xy.min(axis=0), 0.0) if len(xy) else np.zeros(2)
    hi = np.maximum(xy.max(axis=0), (DOMAIN.x_m, DOMAIN.y_m)) if len(xy) else np.array(
        [DOMAIN.x_m, DOMAIN.y_m])
    if np.all(lo >= -0.5) and np.all(hi <= np.array([DOMAIN.x_m, DOMAIN.y_m]) + 0.5):
        ax.set_xlim(0, DOMAIN.x_m)
        ax.set_ylim(0, DOMAIN.y_m)
        return
    pad = 0.04 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.add_patch(Rectangle((0.0, 0.0), DOMAIN.x_m, DOMAIN.y_m, fill=False, ec="k", lw=1.4,
                           zorder=7))
    handles["operating area"] = Line2D([], [], color="k", lw=1.4)


def _draw_zoom(ax, zax, lg: RunLog, auv: np.ndarray, est: np.ndarray, handles: dict) -> None:
    """The zoom ``zax`` on one AUV's estimates (:func:`_zoom_window`), each joined to the true
    position it estimates, and its frame on the map ``ax``."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    k, mid, cx, cy, half = _zoom_window(auv, est, lg)
    c = _AUV_COLORS[k % 4]
    lo, hi = max(0, mid - 60), min(len(auv), mid + 61)
    for i in range(lo, hi):  # each estimate joined to the true position it estimates
        zax.plot([auv[i, k, 0], est[i, k, 0]], [auv[i, k, 1], est[i, k, 1]],
                 color="0.3", lw=0.5, zorder=4)
    zax.plot(est[lo:hi, k, 0], est[lo:hi, k, 1], ".", color=c, mec="k", mew=0.3,
             ms=6, zorder=6)
    zax.set_xlim(cx - half, cx + half)
    zax.set_ylim(cy - half, cy + half)
    zax.set_aspect("equal")
    err = np.hypot(*(est[lo:hi, k, :2] - auv[lo:hi, k, :2]).T)
    t = [m["t_s"] for m in lg.topic("/vehicles")]
    zax.set_title(f"zoom on AUV {k} ({2 * half:.0f} m wide), t = {t[lo]:.0f}-"
                  f"{t[hi - 1]:.0f} s\ndots: USBL/EKF estimates, each joined\nto "
                  f"the true position (line); mean error {np.nanmean(err):.2f} m",
                  fontsize=9)
    zax.set_xlabel("x (m)")
    zax.set_ylabel("y (m)")
    zax.grid(alpha=0.3)
    ax.add_patch(Rectangle((cx - half, cy - half), 2 * half, 2 * half, fill=False,
                           ec="k", lw=1.0, zorder=7))
    ax.annotate("zoom", (cx + half, cy + half), fontsize=7, zorder=7,
                xytext=(2, 2), textcoords="offset points")
    handles["USBL/EKF estimate"] = Line2D([], [], color="0.3", lw=0.6, ls=":",
                                          marker=".", ms=6, mfc="0.5")


def _trajectory_legend(handles: dict) -> dict:
    """The legend's entries: the markers of every panel around the AUVs' and the estimates'
    ``handles``."""
    from matplotlib.lines import Line2D

    return {"sensor node": Line2D([], [], ls="", marker="s", color="tab:red", mec="k", ms=6),
            "serviced node": Line2D([], [], ls="", marker="o", mfc="none",
                                    mec="tab:green", mew=1.8, ms=11),
            "USV": Line2D([], [], color="k", ls="--", lw=1.4),
            "USV end": Line2D([], [], ls="", marker="^", color="k", ms=8),
            **handles,
            "AUV start": Line2D([], [], ls="", marker="o", color="0.7", mec="k", ms=7),
            "AUV end": Line2D([], [], ls="", marker="X", color="0.7", mec="k", ms=8)}


def plot_trajectories(logs: list[RunLog], summaries: list[LogSummary], path: Path,
                      guard: OutputGuard | None = None) -> tuple[Path | None, list[str]]:
    """Paper Fig. 10: AUV (true and estimated) and USV tracks, sensor nodes (ringed where
    serviced), over the current speed and streamlines at the AUVs' depth (the log's sea-field
    picture nearest to the middle of the episode), with a zoom on AUV 0 that shows its
    USBL/EKF estimates against its true track; the legend is outside the axes."""
    fig, notes = trajectories_figure(logs, summaries)
    if fig is None:
        return None, notes
    _savefig(fig, path, guard)
    return path, notes


def _moving_average(x: np.ndarray, w: int) -> np.ndarray:
    if len(x) < w or w < 2:
        return x
    ok = np.isfinite(x)
    c = np.convolve(np.where(ok, x, 0.0), np.ones(w), mode="same")
    n = np.convolve(ok.astype(float), np.ones(w), mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return c / n


def plot_positioning_error(logs: list[RunLog], summaries: list[LogSummary], path: Path,
                           guard: OutputGuard | None = None) -> tuple[Path | None, list[str]]:
    """Paper Fig. 11: the horizontal positioning error of the EKF estimate (the filtered USBL
    fixes, the logs' ``/localisation`` ``error_m``) against time, averaged over the AUVs, one
    line per log, i.e. one episode (labelled by its USV planner); a single log shows each
    AUV."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    drawn = 0
    for lg, s in zip(logs, summaries, strict=True):
        msgs = [m for m in lg.topic("/localisation") if m["step"] > 0]
        if not msgs:
            continue
        t = np.array([m["t_s"] for m in msgs])
        err = np.array([_arr(m["error_m"]) for m in msgs])
        if len(logs) == 1:
            for k in range(err.shape[1]):
                c = _AUV_COLORS[k % 4]
                ax.plot(t, err[:, k], color=c, lw=0.5, alpha=0.35)
                ax.plot(t, _moving_average(err[:, k], 25), color=c, lw=1.6,
                        label=f"AUV {k} (mean {np.nanmean(err[:, k]):.2f} m)")
        else:
            mean = np.nanmean(err, axis=1)
            line, = ax.plot(t, _moving_average(mean, 25), lw=1.6,
                            label=f"{s.label} (mean {np.nanmean(mean):.2f} m)")
            ax.plot(t, mean, color=line.get_color(), lw=0.5, alpha=0.3)
        drawn += 1
    if not drawn:
        plt.close(fig)
        return None, ["positioning error: no /localisation messages in any log"]
    ax.set_xlabel("time (s)")
    ax.set_ylabel("horizontal positioning error (m)")
    ax.set_title("EKF estimate's horizontal positioning error, one logged episode per line "
                 "(thin: per step, thick: 25-step moving average)", fontsize=9)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _savefig(fig, path, guard)
    return path, []


#: What the logged criterion value of each FIM criterion is: (axis label, better).
CRITERION_AXES = {
    "aopt": ("Σ_k trace J_k⁻¹ (m²): the AUVs' position CRBs", "lower"),
    "dopt": ("Σ_k log det J_k (J_k in m⁻²)", "higher"),
    "paper": ("det Σ_k J_k (m⁻⁴)", "higher"),
}


def _criterion_of(lg: RunLog) -> str | None:
    """The FIM criterion a log's planner used (its planner_kwargs, else the default), or None
    for a planner without one."""
    cfg = lg.start.get("task_config", {})
    if str(cfg.get("usv_planner", "")) != "fim":
        return None
    kw = cfg.get("planner_kwargs")
    if isinstance(kw, dict) and kw.get("criterion"):
        return str(kw["criterion"])
    from usvauv_mj.planning.planner import FimPlannerConfig

    return FimPlannerConfig().criterion


def criterion_figure(logs: list[RunLog], summaries: list[LogSummary]):
    """The figure of :func:`plot_criterion` (not saved) and notes, or (None, notes)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    notes, drawn, kinds = [], 0, []
    for lg, s in zip(logs, summaries, strict=True):
        msgs = lg.topic("/planning")
        if not msgs:
            notes.append(f"FIM criterion: {lg.path.name} has no /planning messages")
            continue
        pts = [(m["t_s"], m["criterion_value"]) for m in msgs
               if m.get("criterion_value") is not None]
        if not pts:
            notes.append(f"FIM criterion: {lg.path.name} ({s.planner}) has no criterion values")
            continue
        kind = _criterion_of(lg)
        kinds.append(kind)
        t, c = np.array(pts).T
        ax.step(t, c, where="post", lw=1.4, label=(s.label or s.planner) + (
            f" ({kind})" if kind and kind not in (s.label or "") else ""))
        new = [(m["t_s"], m["criterion_value"]) for m in msgs if m.get("new_plan")
               and m.get("criterion_value") is not None]
        if new:
            tn, cn = np.array(new).T
            ax.plot(tn, cn, ".", ms=4, color=ax.lines[-1].get_color())
        drawn += 1
    if not drawn:
        plt.close(fig)
        return None, notes
    values = np.concatenate([ln.get_ydata() for ln in ax.lines]).astype(float)
    values = values[np.isfinite(values)]
    if len(values) and values.min() > 0 and values.max() / values.min() > 100:
        ax.set_yscale("log")  # planners far apart: keep every curve readable
    ax.set_xlabel("time (s)")
    if len(set(kinds)) == 1 and kinds[0] in CRITERION_AXES:
        label, better = CRITERION_AXES[kinds[0]]
        ax.set_ylabel(f"{label}\n({better} is better)")
        what = f"criterion ({kinds[0]}) of the USV's plans: {better} is better"
    else:
        ax.set_ylabel("criterion of the plan\n(aopt: m², lower is better; dopt, paper: "
                      "higher is better)")
        what = "criteria of the USV's plans (legend: which)"
    ax.set_title(f"FIM {what} (dots: new optimisations)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="outside right upper" if drawn > 3 else "best")
    return fig, notes


def plot_criterion(logs: list[RunLog], summaries: list[LogSummary], path: Path,
                   guard: OutputGuard | None = None) -> tuple[Path | None, list[str]]:
    """Paper Fig. 8: the FIM criterion value of each USV plan against time, with its unit and
    which way is better (:data:`CRITERION_AXES`)."""
    fig, notes = criterion_figure(logs, summaries)
    if fig is None:
        return None, notes
    _savefig(fig, path, guard)
    return path, notes


def buffers_figure(logs: list[RunLog], summaries: list[LogSummary]):
    """The figure of :func:`plot_buffers` (not saved) and notes, or (None, notes)."""
    import matplotlib as mpl

    usable = [(lg, s) for lg, s in zip(logs, summaries, strict=True) if lg.topic("/task")]
    if not usable:
        return None, ["node buffers: no /task messages in any log"]
    plt = _plt()
    n = len(usable)
    fig, axes = plt.subplots(n, 1, figsize=(9.0, 4.6 * n), squeeze=False, layout="constrained")
    for ax, (lg, s) in zip(axes[:, 0], usable, strict=True):
        msgs = lg.topic("/task")
        t = np.array([m["t_s"] for m in msgs])
        buf = np.array([_arr(m["buffers_units"]) for m in msgs])
        nodes = lg.topic("/task/nodes")
        cap = float(nodes[0]["capacity_units"]) if nodes else float(np.nanmax(buf))
        rates = _arr(nodes[0]["rates_per_step"]) if nodes else np.zeros(buf.shape[1])
        levels = np.unique(rates)
        if 1 < len(levels) <= 8:  # a few discrete rates: one colour each
            cmap = plt.get_cmap("viridis", len(levels))
            edges = np.concatenate([[levels[0] - 0.5], (levels[1:] + levels[:-1]) / 2,
                                    [levels[-1] + 0.5]])
            norm = mpl.colors.BoundaryNorm(edges, len(levels))
            ticks = levels
        else:
            cmap = plt.get_cmap("viridis")
            lo, hi = float(levels[0]), float(levels[-1])
            norm = mpl.colors.Normalize(lo, hi if hi > lo else lo + 1.0)
            ticks = None
        for i in range(buf.shape[1]):
            ax.plot(t, buf[:, i], lw=0.6, alpha=0.7, color=cmap(norm(rates[i])))
        ax.plot(t, buf.mean(axis=1), "k", lw=2.0, label="mean buffer")
        ax.axhline(cap, color="0.25", ls=":", lw=1.2, label=f"buffer capacity ({cap:g})")
        ev = [(m["t_s"]) for m in msgs for x in m["reward_terms"]["transmission"] if x > 0]
        if ev:
            ax.plot(ev, np.full(len(ev), cap * 1.06), "v", color="tab:green", ms=5,
                    label=f"service events ({len(ev)})")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("buffer (units)")
        ax.set_ylim(0, cap * 1.12)
        ax.set_xlim(t[0], t[-1])
        ax2 = ax.twinx()
        nfull = np.array([m["n_full"] for m in msgs], float)
        ax2.step(t, nfull, where="post", color="tab:red", lw=1.2, label="full buffers N_DO")
        ax2.set_ylabel("full buffers N_DO (nodes)", color="tab:red")
        ax2.tick_params(axis="y", colors="tab:red")
        top = max(1.0, float(nfull.max()))
        # N_DO in the lower part, the buffers' capacity line and services above it
        ax2.set_ylim(0, top / 0.7)
        ax2.yaxis.set_major_locator(mpl.ticker.MaxNLocator(integer=True))
        sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
        cb = fig.colorbar(sm, ax=[ax, ax2], pad=0.01, aspect=30, ticks=ticks)
        cb.set_label("node data rate (units per 1 s step)")
        ax.set_title(f"{s.label or s.planner}: the sensor nodes' buffers (one line per node, "
                     "coloured by its data rate)", fontsize=10)
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper center", bbox_to_anchor=(0.5, -0.13),
                  ncol=4, fontsize=8, frameon=False)
    return fig, []


def plot_buffers(logs: list[RunLog], summaries: list[LogSummary], path: Path,
                 guard: OutputGuard | None = None) -> tuple[Path | None, list[str]]:
    """The sensor nodes' buffers over time (one thin line per node, coloured by its data
    rate, with a colour bar), their mean, the capacity, the number of full buffers (N_DO,
    right axis) and the service events; the legend is below the axes."""
    fig, notes = buffers_figure(logs, summaries)
    if fig is None:
        return None, notes
    _savefig(fig, path, guard)
    return path, notes


def make_figures(logs: list[RunLog], summaries: list[LogSummary], out_dir: str | os.PathLike,
                 guard: OutputGuard | None = None) -> tuple[list[Path], list[str]]:
    """Draws every figure into ``out_dir``.

    Args:
        logs, summaries: the logs and their :func:`summarize`.
        out_dir: the folder.
        guard: the command's :class:`~usvauv_mj.safeio.OutputGuard` of ``out_dir`` (None:
            ``analyze``'s).

    Returns:
        (paths written, notes on what could not be drawn).

    Raises:
        OutputError: a figure is not the command's to replace, or cannot be written.
    """
    out = Path(out_dir)
    guard = guard or OutputGuard(out, "analyze")
    guard.check(FIGURE_FILES)
    files, notes = [], []
    for fn, name in zip((plot_trajectories, plot_positioning_error, plot_criterion,
                         plot_buffers), FIGURE_FILES, strict=True):
        p, n = fn(logs, summaries, out / name, guard)
        notes.extend(n)
        if p is not None:
            files.append(p)
    return files, notes


def analyze(paths: Sequence[str | os.PathLike], out_dir: str | os.PathLike,
            figures: bool = True, force: bool = False) -> AnalysisReport:
    """Reads logs, recomputes their metrics, writes the table and the figures.

    Args:
        paths: one or more ``.mcap`` logs.
        out_dir: where to write ``metrics.md``, ``metrics.csv`` and the figures.
        figures: draw the figures.
        force: replace files in ``out_dir`` that ``analyze`` did not make (by default they
            are refused before any log is read: e.g. a run folder's own ``metrics.csv``).

    Returns:
        The :class:`AnalysisReport`; ``notes`` lists every file that could not be used and
        everything that was missing.

    Raises:
        AnalysisError: no log could be analysed at all.
        OutputError: an output is not ``analyze``'s to replace, or cannot be written.
    """
    if not paths:
        raise AnalysisError("no log given")
    guard = OutputGuard(out_dir, "analyze", force)
    guard.check(METRICS_FILES + (FIGURE_FILES if figures else ()))
    logs, summaries, notes = [], [], []
    for p in paths:
        lg = None
        try:
            lg = read_log(p)
            s = summarize(lg)
        except (LogError, AnalysisError) as exc:
            why = f" (read: {'; '.join(lg.problems[:1])})" if lg is not None and lg.problems \
                else ""
            notes.append(f"skipped {p}: {exc}{why}")
            continue
        except (ValueError, TypeError, KeyError, IndexError, AttributeError) as exc:
            # content the checks above did not foresee: this file is skipped, not the command
            notes.append(f"skipped {p}: malformed content ({type(exc).__name__}: "
                         f"{str(exc)[:200]})")
            continue
        logs.append(lg)
        summaries.append(s)
        notes.extend(f"{lg.path.name}: {n}" for n in s.notes)
    if not summaries:
        raise AnalysisError("no usable log: " + "; ".join(notes))
    _labels(summaries)
    rows = metrics_rows(summaries)
    files = write_metrics(rows, out_dir, guard)
    if figures:
        figs, fig_notes = make_figures(logs, summaries, out_dir, guard)
        files += figs
        notes += fig_notes
    return AnalysisReport(summaries=summaries, files=files, notes=notes,
                          table=format_metrics_table(rows),
                          terminal_table=format_terminal_table(rows))
