"""The experiments' figures (PNG), in the layout of the paper's; each states budget and seeds.

Every figure is drawn from the records only and saved without a timestamp or version in its
metadata (``metadata={"Software": None}``), so the same records give the same bytes. Error
bars and bands are drawn only where their n > 1; a footer names the seeds the data come from.
"""

from __future__ import annotations

import csv
import textwrap
from pathlib import Path

import numpy as np

__all__ = ["draw", "draw_eval", "moving_average", "FIGURE_FILES", "SAVE_KW"]

SAVE_KW = {"dpi": 110, "metadata": {"Software": None}}
"""``savefig`` options of every figure: no version string, so the bytes depend on the data."""


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over ``window`` episodes (fewer at the start)."""
    x = np.asarray(x, float)
    c = np.cumsum(np.insert(x, 0, 0.0))
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def _save(guard, name: str, fig, tag: str) -> Path:
    # a footer that the layout engine makes room for (fig.text would overlap the x labels)
    fig.supxlabel(tag, x=0.99, ha="right", fontsize=7, color="0.3")
    plt = _plt()
    try:
        return guard.save_figure(name, fig, **SAVE_KW)
    finally:
        plt.close(fig)


def _write_table(guard, stem: str, head: str, rows: list[dict]) -> list[Path]:
    """``<stem>.md`` (``head`` then the rows) and ``<stem>.csv`` through ``guard``."""
    from usvauv_mj.apps.experiments.records import csv_text, markdown_table

    return [guard.write_text(f"{stem}.md", head + markdown_table(rows) + "\n"),
            guard.write_text(f"{stem}.csv", csv_text(rows))]


def _figure_legend(fig, axes, first: str | None = None) -> None:
    """One legend for all of ``axes``, beside them (it covers no panel's data): each label
    once, in the order first drawn, ``first``'s labels (a substring) ahead."""
    handles: dict = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    if handles:
        order = list(handles)
        if first is not None:
            order.sort(key=lambda lab: first not in lab)
        fig.legend([handles[lab] for lab in order], order, loc="outside right center",
                   fontsize=8)


def _train_curves(trial) -> dict | None:
    if trial.record_dir is None or not trial.recorded:
        return None
    path = trial.record_dir / "train.csv"
    if not path.is_file():
        return None
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    return {k: np.asarray([float(r[k] or "nan") for r in rows]) for k in
            ("episode", "SDR_Mbps", "EC_W", "ARPT")}


def _curves(spec, rows, trials, budget, seeds, guard, tag):
    """Fig. 4: SDR, EC, ARPT per training episode (25-episode moving average), mean ± std
    over seeds, per algorithm and sea."""
    plt = _plt()
    from dataclasses import replace

    by_key = {t.key: t for t in trials}
    seas = list(dict.fromkeys(c.trial.sea for c in spec.conditions))
    grid = plt.subplots(len(seas), 3, figsize=(15, 3.8 * len(seas)), constrained_layout=True,
                        squeeze=False)
    fig, all_axes = grid
    untrained: dict[str, list[str]] = {sea: [] for sea in seas}
    for cond in spec.conditions:
        axes = all_axes[seas.index(cond.trial.sea)]
        curves = []
        for s in seeds:
            t = by_key.get(replace(cond.trial, seed=s).key(budget))
            c = _train_curves(t) if t is not None else None
            if c is not None:
                curves.append(c)
        if not curves:
            untrained[cond.trial.sea].append(cond.label)
            continue
        n = min(len(c["episode"]) for c in curves)
        ep = curves[0]["episode"][:n]
        for ax, key, label in zip(axes, ("SDR_Mbps", "EC_W", "ARPT"),
                                  ("sum data rate (Mbps)", "energy consumption (W)",
                                   "average reward per timestep"), strict=True):
            m = np.stack([moving_average(c[key][:n], 25) for c in curves])
            mu = m.mean(0)
            line, = ax.plot(ep, mu, label=f"{cond.label} (n={len(curves)})")
            if len(curves) > 1:  # a band only where there is a spread
                sd = m.std(0, ddof=1)
                ax.fill_between(ep, mu - sd, mu + sd, color=line.get_color(), alpha=0.2)
            ax.set(xlabel="episode", ylabel=label)
    for i, sea in enumerate(seas):
        missing = ", ".join(untrained[sea])
        for ax, t in zip(all_axes[i], "abc", strict=True):
            ax.set_title(f"({t}) {sea} sea")
            ax.grid(alpha=0.3)
            if not ax.get_lines():  # an empty panel says why it is empty
                ax.set(xticks=[], yticks=[])
                ax.text(0.5, 0.5, "\n".join(["no trial recorded yet:",
                                              *textwrap.wrap(missing, 50)]),
                        transform=ax.transAxes, ha="center", va="center", color="0.35")
        if all_axes[i, 0].get_legend_handles_labels()[0]:
            all_axes[i, 0].legend(fontsize=8, title_fontsize=8,
                                  title=f"n=0 (not recorded yet): {missing}" if missing else None)
    fig.suptitle("Training curves, 25-episode moving average, mean over seeds (band: ± std "
                 "where n > 1)")
    return [_save(guard, "fig4_curves.png", fig, tag)]


def _series(rows, col):
    """x, mean, std (NaN where n = 1) and n of column ``col`` per row with values."""
    xs, mu, sd, ns = [], [], [], []
    from usvauv_mj.stats import mean_std

    for r in rows:
        if not r.values or col not in r.values[0]:
            continue
        m, s, n = mean_std([v[col] for v in r.values])
        if n == 0:
            continue
        xs.append(r.x)
        mu.append(m)
        sd.append(s)
        ns.append(n)
    return np.asarray(xs, float), np.asarray(mu), np.asarray(sd, float), np.asarray(ns, int)


def _error_bars(ax, x, mu, sd, n, **kw) -> None:
    """Error bars (± std) at the points with n > 1 only."""
    many = n > 1
    if np.any(many):
        ax.errorbar(np.asarray(x)[many], mu[many], yerr=sd[many], fmt="none", ecolor="k",
                    capsize=5, **kw)


def _sweep(spec, rows, trials, budget, seeds, guard, tag):
    """Figs. 5 and 6: metrics against the weight factor (log axis), mean ± std over seeds."""
    plt = _plt()
    cols = ["SDR (Mbps)", "EC (W)", "SSN"]
    if spec.name == "fig6":
        cols = ["safety violations", *cols]
        for r in rows:
            for v in r.values:
                v["safety violations"] = v.get("collisions", 0.0) + v.get("border", 0.0)
    fig, axes = plt.subplots(1, len(cols), figsize=(4.2 * len(cols), 3.8),
                             constrained_layout=True)
    for ax, col, letter in zip(axes, cols, "abcd", strict=False):
        x, mu, sd, n = _series(rows, col)
        if x.size:
            ax.plot(x, mu, marker="o", label="mean over seeds")
            _error_bars(ax, x, mu, sd, n)
        ax.set(xscale="log", xlabel=spec.x_label, ylabel=col, title=f"({letter}) {col}")
        ax.minorticks_off()  # a log axis under a decade labels its minor ticks, overlapping
        if x.size:  # each weight's n under its tick, where no error bar crosses it
            ax.set_xticks(x, [f"{v:g}\nn={ni}" for v, ni in zip(x, n, strict=True)])
        ax.grid(alpha=0.3)
    fig.suptitle(f"{spec.title}; error bars ± std over seeds where n > 1; under each weight "
                 "its n of training seeds")
    return [_save(guard, f"{spec.name}.png", fig, tag)]


def _bars(spec, rows, trials, budget, seeds, guard, tag):
    """Fig. 7: ARPT, SDR, EC, SSN against N (bars, mean ± std over seeds).

    Each N's tick says its n, so no note sits on a bar's error bar or a baseline's mark, and
    one legend for the four panels stands beside them, where it covers no data.
    """
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11.5, 7.8), constrained_layout=True)
    for ax, col, letter in zip(axes.flat, ("ARPT", "SDR (Mbps)", "EC (W)", "SSN"), "abcd",
                               strict=True):
        x, mu, sd, n = _series(rows, col)
        if x.size:
            ax.bar(x, mu, color="tab:blue", alpha=0.8, label="trained (mean over seeds)")
            _error_bars(ax, x, mu, sd, n)
        # greedy a diamond: a bar-like "_" mark reads as an error bar's cap
        for b, marker, color in (("greedy", "D", "k"), ("random", "x", "tab:red")):
            bx = [r.x for r in rows if b in r.baselines and col in r.baselines[b][0]]
            by = [r.baselines[b][0][col] for r in rows
                  if b in r.baselines and col in r.baselines[b][0]]
            if bx:
                ax.scatter(bx, by, marker=marker, s=40 if marker == "D" else 50, color=color,
                           linewidths=2, zorder=3, label=f"{b} (the same episodes)")
        ax.margins(y=0.08)
        ticks = sorted({int(r.x) for r in rows} | {int(v) for v in x})
        count = {int(xi): int(ni) for xi, ni in zip(x, n, strict=True)}
        ax.set_xticks(ticks, [f"{t}\nn={count.get(t, 0)}" for t in ticks])
        if ticks:
            ax.set_xlim(ticks[0] - 0.6, ticks[-1] + 0.6)
        ax.set(xlabel=spec.x_label, ylabel=col, title=f"({letter}) {col}")
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("\n".join([*textwrap.wrap(spec.title, 110), "error bars ± std over seeds "
                             "where n > 1; under each N its n of training seeds"]))
    _figure_legend(fig, axes.flat, first="trained")
    return [_save(guard, "fig7_team_size.png", fig, tag)]


def _fim_maps(spec, rows, trials, budget, seeds, guard, tag):
    """Fig. 9: the criterion over the area for the paper's AUV configurations, with the DE
    optimum, for the paper's -det J and for aopt; a table of the optima."""
    from usvauv_mj.apps.experiments.specs import FIG9_AUVS
    from usvauv_mj.apps.fim_plot import draw_fim_map, fim_map

    plt = _plt()
    files, lines = [], []
    footer = "no training: no budget or seeds apply"
    guard.check([f"fig9_n{n}_{c}.png" for n in FIG9_AUVS for c in ("paper", "aopt")]
                + ["fig9_fim_maps.png"])
    # the paper's layout, one panel per N, with aopt's maps in a second row
    grid_fig, axes = plt.subplots(2, len(FIG9_AUVS), figsize=(5.2 * len(FIG9_AUVS), 9.4),
                                  constrained_layout=True, squeeze=False)
    for j, (n, (auvs, paper_opt)) in enumerate(FIG9_AUVS.items()):
        for i, criterion in enumerate(("paper", "aopt")):
            m = fim_map(auvs, criterion=criterion, depth_m=100.0)
            fig, ax = plt.subplots(figsize=(6.4, 5.4), constrained_layout=True)
            try:
                draw_fim_map(ax, m)
            except BaseException:
                plt.close(fig)
                raise
            files.append(_save(guard, f"fig9_n{n}_{criterion}.png", fig, footer))
            label = "the paper's -det J" if criterion == "paper" else "aopt (sum of CRBs)"
            draw_fim_map(axes[i, j], m, fontsize=7,
                         title=f"({'abcdef'[3 * i + j]}) N = {n}, {label}")
            axes[i, j].plot(*paper_opt, marker="X", ms=11, color="tab:orange", mec="k",
                            ls="none", label=f"paper's optimum ({paper_opt[0]:.1f}, "
                                             f"{paper_opt[1]:.1f}) m")
            axes[i, j].legend(loc="upper right", fontsize=7)
            opt = m["optimum_xy"]
            lines.append({"N": n, "criterion": criterion, "AUVs (m)": str(list(auvs)),
                          "DE optimum (m)": f"({opt[0]:.2f}, {opt[1]:.2f})",
                          "grid optimum (m)": "({:.1f}, {:.1f})".format(*m["grid_optimum_xy"]),
                          "paper's optimum (m)": f"({paper_opt[0]:.2f}, {paper_opt[1]:.2f})"})
    grid_fig.suptitle("FIM maps with their optima (Fig. 9): AUVs at 100 m depth, DE at nit 24")
    files.append(_save(guard, "fig9_fim_maps.png", grid_fig, footer))
    head = ("# FIM maps with their optima (Fig. 9)\n\nAUVs at 100 m depth (the task's cruise "
            "depth), the USV's array at z = 0, DE at nit 24 (seed 0), grid at 1 m; no "
            "training, so no budget or seeds apply. The paper's optimum is for its own "
            "-det J criterion on its 2-D kinematic model.\n\n")
    return files + _write_table(guard, "table", head, lines)


# -- evaluation-only artefacts: drawn from the rows' records -----------------------------------
def _npz(plan, name: str) -> dict | None:
    """A row's ``curves.npz`` or ``trace.npz`` (None: not recorded)."""
    path = plan.record_dir / name
    if not plan.recorded or not path.is_file():
        return None
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _smooth(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing ``window``-step mean of a curve, NaN-aware (fewer steps at the start)."""
    x = np.asarray(x, float)
    ok = np.isfinite(x)
    c = np.cumsum(np.insert(np.where(ok, x, 0.0), 0, 0.0))
    k = np.cumsum(np.insert(ok.astype(float), 0, 0.0))
    idx = np.arange(1, x.size + 1)
    lo = np.maximum(0, idx - window)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (c[idx] - c[lo]) / (k[idx] - k[lo])
    return np.where(ok, out, np.nan)


_LINESTYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (3, 1)), (0, (1, 2)))
"""One per row, so that rows whose curves coincide stay visible under each other."""


def _curve(ax, t, mean, std, n, label, window: int = 1, band: bool = True, **kw):
    """A mean curve over the episodes, with (``band``) a ± std band where more than one
    episode is still running; ``window`` > 1 smooths both (a trailing mean)."""
    m, sd = (_smooth(mean, window), _smooth(std, window)) if window > 1 else (mean, std)
    line, = ax.plot(t, m, label=label, **kw)
    band = band & (n > 1) & np.isfinite(sd)
    if np.any(band):
        ax.fill_between(t, np.where(band, m - sd, np.nan), np.where(band, m + sd, np.nan),
                        color=line.get_color(), alpha=0.15, lw=0)
    return line


def _quantile_curve(ax, c, q: str, label: str, **kw):
    """A row's median over the episodes with its 10–90 % band (a band inside the data, for a
    log axis); records written before the quantiles were kept fall back to mean ± std."""
    if f"{q}_q50" not in c:
        return _curve(ax, c["t_s"], c[f"{q}_mean"], c[f"{q}_std"], c[f"{q}_n"],
                      label.format(stat="mean ± std"), **kw)
    t, n = c["t_s"], c[f"{q}_n"]
    line, = ax.plot(t, c[f"{q}_q50"], label=label.format(stat="median, 10–90 % band"), **kw)
    lo, hi = c[f"{q}_q10"], c[f"{q}_q90"]
    band = (n > 1) & np.isfinite(lo) & np.isfinite(hi)
    if np.any(band):
        ax.fill_between(t, np.where(band, lo, np.nan), np.where(band, hi, np.nan),
                        color=line.get_color(), alpha=0.15, lw=0)
    return line


def _n_text(n: np.ndarray) -> str:
    """``20 episodes`` or, where some end early, ``20 episodes (12 at the end)``."""
    if not n.size:
        return "0 episodes"
    first, end = int(n.max()), int(n[-1])
    return f"{first} episodes" + ("" if end == first else f" ({end} still running at the end)")


def _criterion_eval(spec, rows, plans, budget, guard, tag):
    """Fig. 8: the paper's -det J and aopt at the USV over an episode, the median over the
    paired episodes with its 10–90 % band, per N, with the USV planning on aopt and on the
    paper's -det J."""
    plt = _plt()
    ns = sorted({p.row.n_auvs for p in plans})
    fig, axes = plt.subplots(2, len(ns), figsize=(5 * len(ns), 6.8), constrained_layout=True,
                             squeeze=False)
    styles = {"aopt": ("tab:blue", "-"), "paper": ("tab:red", "--")}
    for j, n in enumerate(ns):
        for p in (p for p in plans if p.row.n_auvs == n):
            c = _npz(p, "curves.npz")
            if c is None:
                continue
            crit = dict(p.row.planner_options).get("criterion", "aopt")
            color, ls = styles.get(crit, ("tab:gray", ":"))
            name = "the paper's -det J" if crit == "paper" else crit
            lab = f"USV on {name} ({{stat}}, {_n_text(c['neg_det_j_n'])})"
            _quantile_curve(axes[0, j], c, "neg_det_j", lab, color=color, ls=ls)
            _quantile_curve(axes[1, j], c, "aopt", lab, color=color, ls=ls)
        axes[0, j].set(title=f"({'abc'[j]}) N = {n}", ylabel="-det J at the USV (paper's)")
        axes[1, j].set(title=f"({'def'[j]}) N = {n}", xlabel="t (s)",
                       ylabel="aopt at the USV: sum of position CRBs (m²)", yscale="log")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
    fig.suptitle(textwrap.fill(spec.title, 120), fontsize=10)
    return [_save(guard, "fig8_criterion.png", fig, tag)]


def _trajectories_eval(spec, rows, plans, budget, guard, tag):
    """Fig. 10: the AUVs' and the USV's tracks in three equal time windows of the first paired
    episode, with the sensor nodes (those served in the window filled), each track's start
    (circle) and end (triangle) in the window."""
    from usvauv_mj.domain import DOMAIN

    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.6), constrained_layout=True)
    z = _npz(plans[0], "trace.npz") if plans else None
    if z is not None:
        t = z["t_s"]
        n_steps, n_auvs = z["auv_xy"].shape[:2]
        # every window starts where the previous ended (the first at the reset's positions)
        auv = np.concatenate([z["auv_start_xy"][None], z["auv_xy"]], axis=0)
        usv = np.concatenate([z["usv_start_xy"][None], z["usv_xy"]], axis=0)
        edges = np.linspace(0, n_steps, 4).round().astype(int)
        (x0, x1), (y0, y1) = DOMAIN.area
        allx = np.concatenate([auv[..., 0].ravel(), usv[:, 0], z["nodes_xy"][:, 0]])
        ally = np.concatenate([auv[..., 1].ravel(), usv[:, 1], z["nodes_xy"][:, 1]])
        lim_x = (min(x0, float(np.nanmin(allx))) - 5, max(x1, float(np.nanmax(allx))) + 5)
        lim_y = (min(y0, float(np.nanmin(ally))) - 5, max(y1, float(np.nanmax(ally))) + 5)
        colors = [f"C{k}" for k in range(n_auvs)]
        for w, ax in enumerate(axes):
            a, b = edges[w], max(edges[w] + 1, edges[w + 1])  # steps a+1 .. b
            sl = slice(a, b + 1)  # positions from the window's start to its end
            served = z["servicing"][a:b] & (z["target"][a:b] >= 0)
            hit = np.unique(z["target"][a:b][served]) if served.any() else np.array([], int)
            ax.scatter(*z["nodes_xy"].T, marker="s", s=22, facecolor="none", edgecolor="0.5",
                       label="sensor node")
            if hit.size:
                ax.scatter(*z["nodes_xy"][hit].T, marker="s", s=30, color="tab:green",
                           label="node served in this window")
            for k in range(n_auvs):
                ax.plot(auv[sl, k, 0], auv[sl, k, 1], color=colors[k], label=f"AUV {k}")
                ax.plot(*auv[a, k], "o", color=colors[k], mec="k", ms=6)
                ax.plot(*auv[b, k], "^", color=colors[k], mec="k", ms=7)
            ax.plot(usv[sl, 0], usv[sl, 1], "k--", lw=1.2, label="USV")
            ax.plot(*usv[a], "o", color="k", ms=6)
            ax.plot(*usv[b], "^", color="k", ms=7)
            ax.plot([], [], "o", color="w", mec="k", label="start of the window")
            ax.plot([], [], "^", color="w", mec="k", label="end of the window")
            t_a = 0.0 if a == 0 else float(t[a - 1])
            ax.set(xlim=lim_x, ylim=lim_y, aspect="equal", xlabel="x (m)", ylabel="y (m)",
                   title=f"({'abc'[w]}) time period {w + 1}: {t_a:.0f}-{float(t[b - 1]):.0f} s"
                         f", {hit.size} node(s) served")
            ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls=":",
                                       color="0.4"))
            ax.grid(alpha=0.3)
        _figure_legend(fig, axes)
        end = "the whole episode" if n_steps == budget.steps else \
            f"the episode, which ended early after {n_steps} s"
        fig.suptitle(textwrap.fill(f"{spec.title}; {end}, held-out seed {int(z['seed'])}; "
                                   f"{plans[0].actor_label}", 150), fontsize=10)
    else:
        for ax in axes:
            ax.text(0.5, 0.5, "not evaluated yet", ha="center", va="center",
                    transform=ax.transAxes)
        fig.suptitle(spec.title)
    return [_save(guard, "fig10_trajectories.png", fig, tag)]


def _positioning_eval(spec, rows, plans, budget, guard, tag):
    """Fig. 11: the horizontal positioning error against time per USV planner, (a) of the raw
    USBL fix and (b) of the EKF estimate, each the mean over the paired episodes and the AUVs
    (25-step trailing mean), and (c) the per-episode means with their 95 % CI."""
    from usvauv_mj.stats import mean_ci, mean_std

    plt = _plt()
    fig = plt.figure(figsize=(15, 8.5), constrained_layout=True)
    gs = fig.add_gridspec(2, 2, height_ratios=(1, 1))
    ax_raw, ax_ekf = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    ax_bar = fig.add_subplot(gs[1, :])
    n_eps = "–"
    for j, (r, p) in enumerate(zip(rows, plans, strict=True)):
        c = _npz(p, "curves.npz")
        if c is None:
            continue
        n_eps = _n_text(c["ekf_m_n"])
        for ax, q in ((ax_raw, "raw_m"), (ax_ekf, "ekf_m")):
            mean = float(np.nanmean(c[f"{q}_mean"]))
            _curve(ax, c["t_s"], c[f"{q}_mean"], c[f"{q}_std"], c[f"{q}_n"],
                   f"{r.label} (mean {mean:.3f} m)", window=25, band=False, color=f"C{j}",
                   ls=_LINESTYLES[j % len(_LINESTYLES)])
    for ax, what in ((ax_raw, "(a) raw USBL fix"), (ax_ekf, "(b) EKF estimate")):
        ax.set(xlabel="t (s)", ylabel="horizontal positioning error (m)",
               title=f"{what}: mean over {n_eps} and the AUVs (25-step trailing mean)")
        ax.title.set_fontsize(9)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    # (c) per-episode means, each row with its 95 % CI (t over its episodes)
    labels, width = [r.label for r in rows], 0.38
    for k, (col, q) in enumerate((("raw USBL error (m)", "raw"), ("positioning error (m)",
                                                                   "EKF"))):
        xs = np.arange(len(rows)) + (k - 0.5) * width
        for i, r in enumerate(rows):
            vals = [v[col] for v in r.values if col in v]
            m, _, n = mean_std(vals)
            if n == 0:
                continue
            ax_bar.bar(xs[i], m, width, color="tab:orange" if q == "raw" else "tab:blue",
                       alpha=0.8, label=f"{q} (per-episode mean, 95 % CI where n > 1)"
                       if i == 0 else None)
            if n > 1:
                _, lo, hi, _ = mean_ci(vals)
                ax_bar.errorbar(xs[i], m, yerr=[[m - lo], [hi - m]], fmt="none", ecolor="k",
                                capsize=4)
    ax_bar.set_xticks(np.arange(len(rows)), labels, fontsize=8)
    ax_bar.set(ylabel="horizontal positioning error (m)",
               title="(c) per USV planner: mean of the per-episode errors")
    ax_bar.grid(alpha=0.3, axis="y")
    if ax_bar.get_legend_handles_labels()[0]:
        ax_bar.legend(fontsize=8)
    fig.suptitle(textwrap.fill(spec.title, 120), fontsize=10)
    return [_save(guard, "fig11_positioning.png", fig, tag)]


def _positioning_bars_eval(spec, rows, plans, budget, guard, tag):
    """Fig. 12: (a) the EKF positioning error against nit, mean of the per-episode errors with
    its 95 % CI; (b) against time per nit (mean over the paired episodes and the AUVs)."""
    from usvauv_mj.stats import mean_ci, mean_std

    plt = _plt()
    fig, (ax, ax_t, ax_d) = plt.subplots(1, 3, figsize=(18, 4.8), constrained_layout=True,
                                         gridspec_kw={"width_ratios": (1, 1.4, 1.4)})
    col = "positioning error (m)"
    counts: dict[int, int] = {}  # written under each tick, where no error bar crosses it
    for i, r in enumerate(rows):
        vals = np.asarray([v[col] for v in r.values if col in v], float)
        vals = vals[np.isfinite(vals)]
        m, _, n = mean_std(vals)
        if n == 0:
            continue
        ax.bar(i, m, 0.6, color="tab:blue", alpha=0.8)
        counts[i] = n
        if n > 1:
            _, lo, hi, _ = mean_ci(vals)
            ax.errorbar(i, m, yerr=[[m - lo], [hi - m]], fmt="none", ecolor="k", capsize=5)
    ax.set_xticks(range(len(rows)), [f"{r.label}\nn={counts.get(i, 0)}"
                                     for i, r in enumerate(rows)])
    ax.set(xlabel="nit", ylabel="EKF horizontal positioning error (m)",
           title="(a) mean of the per-episode errors, 95 % CI (t) where n > 1")
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3, axis="y")
    n_eps = "–"
    curves = [(r, _npz(p, "curves.npz")) for r, p in zip(rows, plans, strict=True)]
    ref = next((c for r, c in curves if c is not None and r.x == max(
        (rr.x for rr, cc in curves if cc is not None), default=None)), None)
    ref_label = next((r.label for r, c in curves if c is ref), "")
    for j, (r, c) in enumerate(curves):
        if c is None:
            continue
        n_eps = _n_text(c["ekf_m_n"])
        ls = _LINESTYLES[j % len(_LINESTYLES)]
        _curve(ax_t, c["t_s"], c["ekf_m_mean"], c["ekf_m_std"], c["ekf_m_n"],
               f"{r.label} (mean {float(np.nanmean(c['ekf_m_mean'])):.3f} m)", window=25,
               band=False, color=f"C{j}", ls=ls)
        if c is not ref and ref is not None:
            same = c["ekf_m_n"] == ref["ekf_m_n"]  # the same episodes still running
            d = np.where(same, c["ekf_m_mean"] - ref["ekf_m_mean"], np.nan)
            ax_d.plot(c["t_s"], _smooth(d, 25), color=f"C{j}", ls=ls,
                      label=f"{r.label} − {ref_label} (mean {float(np.nanmean(d)):.2g} m)")
    ax_t.set(xlabel="t (s)", ylabel="EKF horizontal positioning error (m)",
             title=f"(b) mean over {n_eps} and the AUVs (25-step trailing mean)")
    ax_d.axhline(0.0, color="0.5", lw=0.8)
    ax_d.set(xlabel="t (s)", ylabel="difference of the EKF error (m)",
             title=f"(c) against {ref_label} on the same episodes (25-step trailing mean)")
    for a in (ax_t, ax_d):
        a.title.set_fontsize(9)
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    fig.suptitle(textwrap.fill(spec.title, 110), fontsize=10)
    return [_save(guard, "fig12_positioning_nit.png", fig, tag)]


FIGURE_FILES = {"curves": ("fig4_curves.png",), "bars": ("fig7_team_size.png",),
                "criterion": ("fig8_criterion.png",),
                "trajectories": ("fig10_trajectories.png",),
                "positioning": ("fig11_positioning.png",),
                "positioning_bars": ("fig12_positioning_nit.png",),
                "fim_maps": tuple(f"fig9_n{n}_{c}.png" for n in (2, 3, 4)
                                  for c in ("paper", "aopt"))
                + ("fig9_fim_maps.png", "table.md", "table.csv")}
"""What each figure kind writes (``sweep``: ``<name>.png``), checked before any work."""

_KINDS = {"curves": _curves, "sweep": _sweep, "bars": _bars, "fim_maps": _fim_maps}
_EVAL_KINDS = {"criterion": _criterion_eval, "trajectories": _trajectories_eval,
               "positioning": _positioning_eval, "positioning_bars": _positioning_bars_eval}


def draw(kind, spec, rows, trials, budget, seeds, guard, tag) -> list[Path]:
    """Draws figure ``kind`` of a training grid (or Fig. 9) through ``guard``; returns the
    files written."""
    return _KINDS[kind](spec, rows, trials, budget, seeds, guard, tag)


def draw_eval(kind, spec, rows, plans, budget, guard, tag) -> list[Path]:
    """Draws figure ``kind`` of an evaluation-only artefact from its rows' records."""
    return _EVAL_KINDS[kind](spec, rows, plans, budget, guard, tag)
