"""The evaluation's charts (matplotlib, Agg backend). Each function writes one PNG and returns
its path. `agg` rows: dicts with scene, method, budget_index, seconds (median over seeds) and
mean metrics (see evaluate.aggregate)."""
from __future__ import annotations

import os

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

MARKERS = {"PT": "o", "ACP": "s", "A1": "v", "A2": "^", "A3": "<", "B": ">", "FTV": "D", "CEL": "P",
           "IMAGE": "X"}
COLOURS = {m: plt.get_cmap("tab10")(i) for i, m in enumerate(MARKERS)}


def _grid(n):
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.3 * cols, 3.4 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _decorate(ax, title, ylabel, legend=8, title_size=None, xlabel="render time (s)"):
    """Title, axis labels, grid and legend of one panel."""
    ax.set_title(title, fontsize=title_size)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    if legend:
        ax.legend(fontsize=legend)


def _curves(agg, scene, key):
    out = {}
    for r in agg:
        if r["scene"] != scene or not np.isfinite(r.get(key, np.nan)) or r[key] <= 0:
            continue
        out.setdefault(r["method"], []).append((r["seconds"], r[key]))
    return {m: sorted(v) for m, v in out.items()}


def error_vs_time(agg, scenes, key, ylabel, path, title, methods=None, floors=None):
    """Log–log error against render time, one line per method, one panel per scene.
    floors: {(scene, method): value} drawn as short dashed marks (the reference's own noise)."""
    fig, axes = _grid(len(scenes))
    for ax, sc in zip(axes, scenes):
        for m, pts in _curves(agg, sc, key).items():
            if methods and m not in methods:
                continue
            t, e = zip(*pts)
            ax.loglog(t, e, marker=MARKERS.get(m, "o"), color=COLOURS.get(m), ms=4, lw=1.2, label=m)
            if floors and np.isfinite(floors.get((sc, m), np.nan)) and floors[(sc, m)] > 0:
                ax.plot([t[-1] * 0.8, t[-1] * 1.25], [floors[(sc, m)]] * 2, ls=":", color=COLOURS.get(m), lw=1.5)
        ax.set_title(f"{sc}")
        ax.set_xlabel("render time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=min(9, len(labels)), fontsize=8,
                   bbox_to_anchor=(0.5, -0.01))
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fidelity_vs_time(agg, scenes, path, methods=("ACP", "FTV"), refs=None):
    """Texture fidelity (share of remapping-object pixels on the ramp) against time.
    refs: {(scene, method): fidelity of one render at the reference budget}, a dotted level."""
    fig, axes = _grid(len(scenes))
    for ax, sc in zip(axes, scenes):
        for m, pts in _curves(agg, sc, "fidelity").items():
            if m not in methods:
                continue
            t, f = zip(*pts)
            ax.semilogx(t, f, marker=MARKERS.get(m, "o"), color=COLOURS.get(m), ms=4, label=m)
            if refs and np.isfinite(refs.get((sc, m), np.nan)):
                ax.axhline(refs[(sc, m)], ls=":", color=COLOURS.get(m), lw=1)
        ax.set_ylim(-0.02, 1.02)
        _decorate(ax, sc, "fidelity (share on ramp)")
    fig.suptitle("Texture fidelity against time (dotted: one render at the reference budget)", fontsize=10)
    return _save(fig, path)


def blur_vs_budget(rows, path, title):
    """rows: dicts method, seconds (median), blur_mean, blur_sd, label."""
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    for m in sorted({r["method"] for r in rows}):
        rr = sorted([r for r in rows if r["method"] == m], key=lambda r: r["seconds"])
        t = [r["seconds"] for r in rr]
        ax.errorbar(t, [r["blur_mean"] for r in rr], yerr=[r["blur_sd"] for r in rr], marker=MARKERS.get(m, "o"),
                    color=COLOURS.get(m), capsize=3, ms=4, label=m)
    ax.set_xscale("log")
    ax.set_xlabel("render time (s)")
    ax.set_ylabel("10–90 % boundary width (px)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def stability_ladder(points, path, what):
    """The §5.6 cases' error against render time, one panel per case: solid = RMSE on the
    remapping pixels (the whole image where none is visible), dashed = their dark half, dotted
    marks = the reference's own noise on the same pixels. points: summarise_ladder's points;
    what: {case: title}."""
    cases = list(dict.fromkeys(p["case"] for p in points))
    fig, axes = _grid(len(cases))
    for ax, case in zip(axes, cases):
        for m in dict.fromkeys(p["method"] for p in points if p["case"] == case):
            pp = sorted([p for p in points if p["case"] == case and p["method"] == m and np.isfinite(p["seconds"])],
                        key=lambda p: p["index"])
            if not pp:
                continue
            k = pp[0]["key"]
            t = [p["seconds"] for p in pp]
            ax.loglog(t, [p[k] for p in pp], marker=MARKERS.get(m, "o"), color=COLOURS.get(m), ms=4,
                      label=f"{m} ({'remap px' if k == 'rmse_mask' else 'whole image'})")
            if all(np.isfinite(p["rmse_dark"]) for p in pp):
                ax.loglog(t, [p["rmse_dark"] for p in pp], ls="--", marker=MARKERS.get(m, "o"), mfc="none",
                          color=COLOURS.get(m), ms=4, lw=1, label=f"{m} dark half")
            for fl, ls in ((pp[0]["floor"], ":"), (pp[0]["floor_dark"], "-.")):
                if np.isfinite(fl) and fl > 0:
                    ax.plot([t[-1] * 0.8, t[-1] * 1.25], [fl] * 2, ls=ls, color=COLOURS.get(m), lw=1.5)
        _decorate(ax, f"{case}: {what.get(case, '')}"[:60], "RMSE vs own reference (median of seeds)", legend=6,
                  title_size=8)
    fig.suptitle("§5.6 stability cases: error against budget (dotted: the reference's own noise)", fontsize=10)
    return _save(fig, path)


def cost_growth(rows, xkey, xlabel, path, title):
    """Two panels: seconds and the render's peak RSS above the RSS before it (interpreter,
    libraries, scene: ~280 MB here), against xkey, log–log, one line per method."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.5))
    for m in sorted({r["method"] for r in rows}):
        rr = sorted([r for r in rows if r["method"] == m and "seconds" in r], key=lambda r: r[xkey])
        if not rr:
            continue
        x = [r[xkey] for r in rr]
        a1.loglog(x, [r["seconds"] for r in rr], marker=MARKERS.get(m, "o"), color=COLOURS.get(m), label=m)
        a2.loglog(x, [max(r["peak_rss_mb"] - r["pre_rss_mb"], 0.1) for r in rr], marker=MARKERS.get(m, "o"),
                  color=COLOURS.get(m), label=m)
    a1.set_ylabel("render time (s)")
    a2.set_ylabel("peak RSS above pre-render RSS (MB)")
    for a in (a1, a2):
        a.set_xlabel(xlabel)
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def pt_vs_cycles(agg, cycles, scenes, path):
    """PT's RMSE against the Cycles reference over time; dashed: the PT–Cycles floor set by the
    two references' own noise."""
    sc = [s for s in scenes if s in cycles]
    if not sc:
        return None
    fig, axes = _grid(len(sc))
    for ax, s in zip(axes, sc):
        pts = _curves(agg, s, "rmse_cycles").get("PT", [])
        if pts:
            t, e = zip(*pts)
            ax.loglog(t, e, marker="o", label="PT vs Cycles ref")
        pts = _curves(agg, s, "rmse").get("PT", [])
        if pts:
            t, e = zip(*pts)
            ax.loglog(t, e, marker="o", ls="--", alpha=0.6, label="PT vs own ref")
        c = cycles[s]
        ax.axhline(c["ref_vs_cycles"], color="k", lw=0.8, label="PT ref vs Cycles ref")
        ax.axhline(c["floor"], color="grey", lw=0.8, ls=":", label="noise floor of the two refs")
        ax.set_title(s)
        ax.set_xlabel("render time (s)")
        ax.set_ylabel("RMSE")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("PT against Cycles", fontsize=10)
    return _save(fig, path)


def ftv_split(rows, path):
    """FTV error against the swept budget (rays per pixel, or photon passes), the other held at
    the ladder's top; one panel per scene. Times are in the results table."""
    scenes = sorted({r["scene"] for r in rows})
    fig, axes = _grid(len(scenes))
    for ax, sc in zip(axes, scenes):
        for sweep, key, mk in (("rays per pixel", "ftv_rays_per_pixel", "o"), ("photon passes", "ftv_iterations", "s")):
            groups = {}
            for r in rows:
                if r["scene"] == sc and r["sweep"] == sweep:
                    groups.setdefault(r["budget"][key], []).append(r["rmse"])
            if groups:
                x = sorted(groups)
                ax.loglog(x, [float(np.mean(groups[v])) for v in x], marker=mk, label=f"{sweep} swept")
        ax.set_title(sc)
        ax.set_xlabel("value of the swept budget")
        ax.set_ylabel("RMSE vs FTV reference")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("FTV: rays per pixel against photon passes (the other budget at the ladder's top)", fontsize=10)
    return _save(fig, path)
