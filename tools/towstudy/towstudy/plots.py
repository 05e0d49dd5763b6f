"""Figures (PNG, matplotlib Agg) and the Markdown summary of a study."""

from __future__ import annotations

import math

import numpy as np

FIGURES = ("exceedance.png", "mpm_vs_heading.png", "mpm_vs_hs.png")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _sea(r):
    return (r["hs_m"], r["tp_s"], r["gamma"])


def _sea_label(s):
    return f"Hs {s[0]:g} m, Tp {s[1]:g} s, γ {s[2]:g}"


def exceedance(rows, agg, path):
    """Per sea state: empirical exceedance probability of the per-run maximum tension
    (Weibull plotting position i / (n + 1)) per speed and heading, with the fitted Gumbel law."""
    plt = _plt()
    seas = sorted({_sea(r) for r in rows})
    n = max(1, len(seas))
    cols = min(n, 2)
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(6.0 * cols, 4.2 * math.ceil(n / cols)),
                             squeeze=False)
    for ax, sea in zip(axes.flat, seas):
        for a in agg:
            if _sea(a) != sea:
                continue
            x = np.sort([r["tension_max_N"] for r in rows if r["status"] == "ok"
                         and all(r[c] == a[c] for c in ("speed_kn", "hs_m", "tp_s", "gamma", "heading_deg"))])
            if len(x) == 0:
                continue
            p = 1.0 - np.arange(1, len(x) + 1) / (len(x) + 1.0)
            label = f"{a['speed_kn']:g} kn, {a['heading_deg']:g}°"
            line = ax.semilogy(x / 1e3, p, "o", label=label)[0]
            if math.isfinite(a["gumbel_mu_N"]):
                xs = np.linspace(x[0] * 0.95, max(x[-1], a["mpm_N"]) * 1.02, 100)
                q = 1.0 - np.exp(-np.exp(-(xs - a["gumbel_mu_N"]) / a["gumbel_beta_N"]))
                ax.semilogy(xs / 1e3, q, "-", color=line.get_color(), lw=0.8)
        ax.set_title(_sea_label(sea))
        ax.set_xlabel("largest tension of a run [kN]")
        ax.set_ylabel("probability of exceedance per run")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(seas):]:
        ax.set_visible(False)
    fig.suptitle("Per-run maximum tension at the tow point (points) and Gumbel fit (lines)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _errorbar(ax, xs, ys, los, his, label):
    ys, los, his = (np.array(v, dtype=float) for v in (ys, los, his))
    ax.errorbar(xs, ys / 1e3, yerr=[(ys - los) / 1e3, (his - ys) / 1e3], marker="o", capsize=3, label=label)


def mpm_vs_heading(agg, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for cond in sorted({(a["speed_kn"],) + _sea(a) for a in agg}):
        sel = sorted((a for a in agg if (a["speed_kn"],) + _sea(a) == cond), key=lambda a: a["heading_deg"])
        _errorbar(ax, [a["heading_deg"] for a in sel], [a["mpm_N"] for a in sel], [a["mpm_lo_N"] for a in sel],
                  [a["mpm_hi_N"] for a in sel], f"{cond[0]:g} kn, {_sea_label(cond[1:])}")
    exp = agg[0]["exposure_h"] if agg else 3.0
    conf = agg[0]["confidence"] if agg else 0.9
    ax.set_xlabel("wave heading [deg] (180 = head seas)")
    ax.set_ylabel(f"MPM tension over {exp:g} h [kN]")
    ax.set_title(f"Most probable maximum tension, {conf:.0%} interval", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def mpm_vs_hs(agg, path):
    plt = _plt()
    speeds = sorted({a["speed_kn"] for a in agg})
    fig, axes = plt.subplots(1, max(1, len(speeds)), figsize=(5.2 * max(1, len(speeds)), 4.2), squeeze=False)
    for ax, v in zip(axes.flat, speeds):
        for cond in sorted({(a["tp_s"], a["gamma"], a["heading_deg"]) for a in agg if a["speed_kn"] == v}):
            sel = sorted((a for a in agg if a["speed_kn"] == v and (a["tp_s"], a["gamma"], a["heading_deg"]) == cond),
                         key=lambda a: a["hs_m"])
            _errorbar(ax, [a["hs_m"] for a in sel], [a["mpm_N"] for a in sel], [a["mpm_lo_N"] for a in sel],
                      [a["mpm_hi_N"] for a in sel], f"Tp {cond[0]:g} s, γ {cond[1]:g}, {cond[2]:g}°")
        ax.set_title(f"{v:g} kn", fontsize=10)
        ax.set_xlabel("significant wave height Hs [m]")
        ax.set_ylabel("MPM tension [kN]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _md_table(rows, cols, fmt):
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    return head + "".join("| " + " | ".join(fmt(r, c) for c in cols) + " |\n" for r in rows)


def summary(study, rows, agg, path):
    def f(r, c):
        v = r[c]
        if isinstance(v, float):
            if not math.isfinite(v):
                return "–"
            return f"{v / 1e3:.2f}" if c.endswith("_N") else f"{v:g}"
        return str(v)

    cols = ["speed_kn", "hs_m", "tp_s", "gamma", "heading_deg", "runs", "ok", "slack", "failed", "tension_max_mean_N",
            "mpm_N", "mpm_lo_N", "mpm_hi_N", "mpm_rayleigh_N"]
    bad = [r for r in rows if r["status"] != "ok"]
    text = [
        f"# Sea-state study `{study.path.name}`\n",
        f"{len(rows)} runs of {study.duration_s:g} s (statistics over the last {study.duration_s - study.buildup_s:g} s, "
        f"after a {study.buildup_s:g}-s build-up), communication step {study.step_s:g} s, {study.components} wave "
        f"components. Most probable maximum (MPM) of the tow-point tension over {study.exposure_h:g} h from a Gumbel "
        f"fit of the per-run maxima, with its {study.confidence:.0%} parametric-bootstrap interval; "
        f"`mpm_rayleigh` is the Gaussian/Rayleigh up-crossing estimate. Tensions in kN. "
        f"Rows: `results.csv`; this table: `aggregate.csv`.\n",
        _md_table(agg, cols, f),
        "",
        "![exceedance](exceedance.png)\n",
        "![MPM against heading](mpm_vs_heading.png)\n",
        "![MPM against Hs](mpm_vs_hs.png)\n",
    ]
    if bad:
        text.append(f"## Runs not ok ({len(bad)})\n")
        text.append(_md_table(bad, ["speed_kn", "hs_m", "tp_s", "heading_deg", "seed", "status", "message"],
                              lambda r, c: str(r[c]).replace("|", "/")))
    path.write_text("\n".join(text))


def write_all(study, rows, agg):
    out = study.out_dir
    exceedance(rows, agg, out / FIGURES[0])
    mpm_vs_heading(agg, out / FIGURES[1])
    mpm_vs_hs(agg, out / FIGURES[2])
    summary(study, rows, agg, out / "summary.md")
