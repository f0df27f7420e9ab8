#!/usr/bin/env python3
"""The reproduction of Comola et al. (2019) Figs. 2 and 3 from two splash sweeps
(docs/validation-splash.md, "Figs. 2 and 3: the sweep"):

- the reference sweep (bench/figs23_sweep_reference.json): the paper's reference impact,
  V_i = 70 sqrt(g<d>), theta_i = 30 deg, d_i = <d>, on cohesion 0 and F_phi = 1e-7 ... 1e-3 N;
- the series sweep (bench/figs23_sweep_series.json): V_i = 50 and 100 sqrt(g<d>), theta_i = 15
  and 45 deg, d_i = 0.7 and 1.4 <d>, each on the same cohesions, cheapest beds first.

20 impacts a point (`realizations`), one job a point. Fetch the tables from a daemon
(--url, --sweeps) or re-read the committed one (--table), then write

  bench/results/figs23_table.json   the two tables' rows in one sweep-table document
  bench/results/figs23_table.csv    one line a point: the axes, then mean, stderr of each key
  bench/results/figs23_claims.json  P1-P7 (docs/validation.md claims table), measured
  bench/results/figs23_fig2.svg, figs23_fig3.svg (a panel a cohesion), figs23_fig3_overlay.svg,
  figs23_ejecta_energy.svg

Run with the system python (python3-matplotlib, python3-numpy: scripts/packages.txt):

  /usr/bin/python3 bench/figs23.py --url http://127.0.0.1:PORT \
      --sweeps s_REFERENCE s_SERIES
  /usr/bin/python3 bench/figs23.py --table bench/results/figs23_table.json
"""
import argparse
import csv
import json
import math
import os
import sys
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "clients", "python"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from saltus import figures  # noqa: E402

COHESION = "material.cohesion"
IMPACT = ("impactor.speed", "impactor.angle_deg", "impactor.diameter")
KEYS = ("splashed_count.mean", "splashed_per_froude.mean", "splash_speed_ratio.mean",
        "rebound_restitution.mean", "ejecta_kinetic_energy.mean", "bonds_broken.tension",
        "bonds_broken.shear", "fragmentation_number", "froude_number", "bed.porosity",
        "rebound_probability", "wall_seconds")


def fetch(url, sweep):
    with urllib.request.urlopen(f"{url}/v1/sweeps/{sweep}/table", timeout=60) as r:
        return json.load(r)


def merge(tables):
    """One table document: the succeeded rows of each sweep, reference first."""
    rows, keys, trends = [], [], []
    for t in tables:
        for r in t["rows"]:
            if r["succeeded"] == 0:
                continue
            r = dict(r, sweep_id=t["sweep_id"], sweep_point=r["point"], point=len(rows))
            rows.append(r)
        keys += [k for k in t["keys"] if k not in keys]
        trends += [dict(x, sweep_id=t["sweep_id"]) for x in t["trends"]]
    return {"sweep_id": [t["sweep_id"] for t in tables], "scene": "splash",
            "complete": all(t["complete"] for t in tables),
            "state": [t["state"] for t in tables],
            "axes": tables[0]["axes"], "keys": keys, "rows": rows, "trends": trends}


def write_csv(table, path):
    axes = table["axes"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["point", "sweep_id"] + axes + ["succeeded", "expected"] +
                   [f"{k}.{s}" for k in table["keys"] for s in ("mean", "stderr", "count")])
        for r in table["rows"]:
            line = [r["point"], r["sweep_id"]] + [r["axes"].get(a) for a in axes] + \
                   [r["succeeded"], r["expected"]]
            for k in table["keys"]:
                c = r["values"].get(k) or {}
                line += [c.get("mean"), c.get("stderr"), c.get("count")]
            w.writerow(["" if v is None else v for v in line])


def value(row, key):
    """(mean, stderr) of a key; None for the mean of a statistic with no samples (a point
    without ejecta has no V_s)."""
    if key.endswith(".mean"):
        count = row["values"].get(key[: -len(".mean")] + ".count")
        if count is not None and count["mean"] == 0:
            return None, None
    return figures._value(row, key)


def impact_of(row):
    return tuple(row["axes"][a] for a in IMPACT)


def spearman(x, y):
    """Spearman's rho with average ranks; None for fewer than 3 pairs or a constant."""
    if len(x) < 3:
        return None

    def ranks(v):
        order = sorted(range(len(v)), key=lambda i: v[i])
        r = [0.0] * len(v)
        i = 0
        while i < len(v):
            j = i
            while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
                j += 1
            for k in range(i, j + 1):
                r[order[k]] = (i + j) / 2.0
            i = j + 1
        return r

    rx, ry = ranks(x), ranks(y)
    mx, my = sum(rx) / len(rx), sum(ry) / len(ry)
    sxy = sum((a - mx) * (b - my) for a, b in zip(rx, ry))
    sxx = sum((a - mx) ** 2 for a in rx)
    syy = sum((b - my) ** 2 for b in ry)
    return None if sxx == 0 or syy == 0 else sxy / math.sqrt(sxx * syy)


def series(table):
    """Rows by impact (V_i, theta_i, d_i), each sorted by eta_f (the loose bed last: inf)."""
    out = {}
    for r in table["rows"]:
        out.setdefault(impact_of(r), []).append(r)
    for rows in out.values():
        rows.sort(key=lambda r: figures._eta(r) or math.inf)
    return out


def eta_or_inf(r):
    return figures._eta(r) or math.inf


def histogram_stats(row):
    h = row.get("series", {}).get("splash_speed_histogram")
    if not h:
        return None
    edges, counts = h["edges"], h["counts"]
    total = sum(counts) + h.get("above", 0)
    if total == 0:
        return {"ejecta": 0}
    mode = max(range(len(counts)), key=lambda k: counts[k])
    below = sum(c for k, c in enumerate(counts) if edges[k + 1] <= 0.2 + 1e-12)
    return {"ejecta": total, "mode_bin": [edges[mode], edges[mode + 1]],
            "fraction_below_0_2": below / total}


def claims(table):
    by_impact = series(table)
    ref = next(iter(by_impact))  # the reference sweep's rows come first
    out = {"reference_impact": dict(zip(IMPACT, ref)), "per_impact": [], "P2": {}, "P6": []}
    for impact, rows in by_impact.items():
        eta = [eta_or_inf(r) for r in rows]
        entry = {"impact": dict(zip(IMPACT, impact)),
                 "cohesions": [r["axes"][COHESION] for r in rows],
                 "eta_f": [None if math.isinf(e) else e for e in eta]}
        for claim, key in (("P1", "splashed_per_froude.mean"), ("P3", "splash_speed_ratio.mean"),
                           ("P5", "rebound_restitution.mean")):
            # One entry a bed (None where it has no value, e.g. no ejecta); rho over the others.
            values = [value(r, key) for r in rows]
            pairs = [(e, v[0]) for e, v in zip(eta, values) if v[0] is not None]
            entry[claim] = {"key": key, "values": [v[0] for v in values],
                            "stderr": [v[1] for v in values],
                            "spearman_rho": spearman([p[0] for p in pairs], [p[1] for p in pairs]),
                            "n": len(pairs)}
        energy = [value(r, "ejecta_kinetic_energy.mean") for r in rows]
        loose = [e for (e, _), r in zip(energy, rows) if r["axes"][COHESION] == 0]
        positive = [e for e, _ in energy if e is not None and e > 0]
        entry["P4"] = {"ejecta_energy_J": [e for e, _ in energy],
                       "stderr_J": [s for _, s in energy],
                       "relative_to_loose": [e / loose[0] if loose and loose[0] else None
                                             for e, _ in energy],
                       "max_over_min": max(positive) / min(positive) if len(positive) > 1 else None}
        entry["P7"] = {"bonds_broken_tension": [value(r, "bonds_broken.tension")[0] for r in rows],
                       "bonds_broken_shear": [value(r, "bonds_broken.shear")[0] for r in rows]}
        out["per_impact"].append(entry)
    for r in by_impact[ref]:
        out["P6"].append(dict(cohesion=r["axes"][COHESION], eta_f=figures._eta(r),
                              **(histogram_stats(r) or {})))
    # P2: the relative spread of the N_s/Fr_i curves when one impact parameter varies.
    # (max - min) / mean of the three points, of N_s/Fr_i and of N_s itself.
    for k, axis in enumerate(IMPACT):
        entry = {}
        for key in ("splashed_per_froude.mean", "splashed_count.mean"):
            spreads = {}
            for c in sorted({r["axes"][COHESION] for r in table["rows"]}):
                ys = [value(r, key)[0] for r in table["rows"]
                      if r["axes"][COHESION] == c and all(impact_of(r)[m] == ref[m]
                                                           for m in range(3) if m != k)]
                ys = [y for y in ys if y is not None]
                if len(ys) == 3 and sum(ys) > 0:
                    spreads[f"{c:g}"] = (max(ys) - min(ys)) / (sum(ys) / 3)
            entry[key] = spreads
        out["P2"][axis] = entry
    return out


def fig3_panels(table):
    """Fig. 3 as the paper lays it out: one panel a cohesion, the reference impact, the
    share of the ejecta per V_s/V_i bin, the 0.2 V_i line of P6."""
    ref = next(iter(series(table).values()))
    ref = sorted(ref, key=lambda r: -(figures._eta(r) or math.inf))
    fig, axes = plt.subplots(2, 3, figsize=(11, 6), sharex=True, squeeze=False)
    for ax, r in zip([a for line in axes for a in line], ref):
        h = r.get("series", {}).get("splash_speed_histogram")
        eta = figures._eta(r)
        title = f"F_φ = {r['axes'][COHESION]:g} N, " + (f"η_f = {eta:.3g}" if eta else "η_f = ∞")
        stats = histogram_stats(r) or {}
        if h and stats.get("ejecta"):
            total = stats["ejecta"]
            ax.stairs([c / total for c in h["counts"]], h["edges"], fill=True, alpha=0.6)
            title += f"\n{total:g} ejecta, {100 * stats['fraction_below_0_2']:.0f} % below 0.2 V_i"
        else:
            figures._note_empty(ax, "no ejecta")
        ax.axvline(0.2, ls=":", color="k", lw=0.8)
        ax.axvline(0.3, ls="--", color="grey", lw=0.8)
        ax.set_title(title, fontsize=8)
        ax.set_xlim(0, 0.6)
    for ax in axes[1]:
        ax.set_xlabel("V_s / V_i")
    for line in axes:
        line[0].set_ylabel("share of ejecta")
    fig.suptitle("Ejection speeds on the reference impact (Comola et al. 2019, Fig. 3; "
                 "dotted 0.2 V_i, dashed the paper's cohesive peak 0.3 V_i)", fontsize=9)
    fig.tight_layout()
    return fig


def energy_figure(table):
    fig, ax = plt.subplots(figsize=(6, 4))
    for impact, rows in series(table).items():
        label = f"V_i {impact[0]:g} m/s, θ_i {impact[1]:g}°, d_i {impact[2] * 1e6:g} µm"
        figures._errorbar(ax, rows, "ejecta_kinetic_energy.mean", label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("η_f")
    ax.set_ylabel("Σ ½ m V_s² per impact (J)")
    ax.set_title("P4: ejecta energy per impact (dashed: the loose bed)")
    ax.legend(fontsize=6)
    fig.tight_layout()
    return fig


TABLE = None  # the table markdown() reads the reference rows from


def markdown(c):
    """The claims as the Markdown tables of docs/validation-splash.md."""
    def f(v, d=3):
        return "–" if v is None else f"{v:.{d}g}"

    ref_rows = next(iter(series(TABLE).values()))
    lines = []
    for r in ref_rows:
        def pm(key, scale=1.0, d=3):
            m, e = value(r, key)
            return "–" if m is None else f"{f(m * scale, d)} ± {f(None if e is None else e * scale, 2)}"
        h = histogram_stats(r) or {}
        mode = h.get("mode_bin")
        eta = figures._eta(r)
        share = "–" if "fraction_below_0_2" not in h else f"{100 * h['fraction_below_0_2']:.0f} %"
        lines.append(
            f"| {r['axes'][COHESION]:g} | {'∞' if eta is None else f(eta)} | "
            f"{pm('splashed_per_froude.mean')} | {pm('splash_speed_ratio.mean')} | "
            f"{pm('rebound_restitution.mean')} | {pm('ejecta_kinetic_energy.mean', 1e9)} | "
            f"{h.get('ejecta', 0):g} | {'–' if not mode else f'{mode[0]:.3g}–{mode[1]:.3g}'} | "
            f"{share} | "
            f"{f(value(r, 'bonds_broken.tension')[0])} + {f(value(r, 'bonds_broken.shear')[0])} |")
    lines += ["", "| impact (V_i m/s, θ_i °, d_i µm) | F_φ (N) | N_s/Fr_i | V_s/V_i | e | "
             "ejecta energy / loose | P1 ρ | P3 ρ | P5 ρ |", "|---|---|---|---|---|---|---|---|---|"]
    for e in c["per_impact"]:
        i = e["impact"]
        name = f"{i['impactor.speed']:g}, {i['impactor.angle_deg']:g}, {i['impactor.diameter'] * 1e6:g}"
        for k, coh in enumerate(e["cohesions"]):
            def cell(claim):
                vals, errs = e[claim]["values"], e[claim]["stderr"]
                return "–" if vals[k] is None else f"{f(vals[k])} ± {f(errs[k], 2)}"
            rho = [f(e[x]["spearman_rho"], 2) if k == 0 else "" for x in ("P1", "P3", "P5")]
            lines.append(f"| {name if k == 0 else ''} | {coh:g} | {cell('P1')} | {cell('P3')} | "
                         f"{cell('P5')} | {f(e['P4']['relative_to_loose'][k], 2)} | " + " | ".join(rho) + " |")
    lines += ["", "| F_φ (N) | η_f | ejecta | mode (V_s/V_i) | share below 0.2 V_i |", "|---|---|---|---|---|"]
    for r in c["P6"]:
        mode = r.get("mode_bin")
        share = r.get("fraction_below_0_2")
        mode_text = "–" if not mode else f"{mode[0]:.3g}–{mode[1]:.3g}"
        share_text = "–" if share is None else f"{100 * share:.0f} %"
        lines.append(f"| {r['cohesion']:g} | {f(r['eta_f'])} | {r.get('ejecta', 0):g} | "
                     f"{mode_text} | {share_text} |")
    cohesions = sorted({k for v in c["P2"].values() for s in v.values() for k in s}, key=float)
    lines += ["", "| varied | of | " + " | ".join(f"F_φ = {k} N" for k in cohesions) + " |",
              "|---|---|" + "---|" * len(cohesions)]
    for axis, v in c["P2"].items():
        for key, label in (("splashed_per_froude.mean", "N_s/Fr_i"), ("splashed_count.mean", "N_s")):
            cells = [f(v[key].get(k), 2) for k in cohesions]
            lines.append(f"| {axis} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--url")
    p.add_argument("--sweeps", nargs="+")
    p.add_argument("--table", help="re-read a merged table instead of fetching")
    p.add_argument("--results", default=os.path.join(HERE, "results"))
    p.add_argument("--figures", default=os.path.join(HERE, "results"))
    p.add_argument("--markdown", action="store_true", help="print the claims tables and stop")
    a = p.parse_args()
    if a.table:
        with open(a.table) as f:
            table = json.load(f)
    else:
        table = merge([fetch(a.url, s) for s in a.sweeps])
        with open(os.path.join(a.results, "figs23_table.json"), "w") as f:
            json.dump(table, f, indent=1)
        write_csv(table, os.path.join(a.results, "figs23_table.csv"))
    with open(os.path.join(a.results, "figs23_claims.json"), "w") as f:
        json.dump(claims(table), f, indent=1)
    if a.markdown:
        global TABLE
        TABLE = table
        print(markdown(claims(table)))
        return 0
    os.makedirs(a.figures, exist_ok=True)
    for name, fig in (("figs23_fig2", figures.fig2(table)), ("figs23_fig3", fig3_panels(table)),
                      ("figs23_fig3_overlay", figures.fig3(table)),
                      ("figs23_ejecta_energy", energy_figure(table))):
        path = os.path.join(a.figures, name + ".svg")
        fig.savefig(path, bbox_inches="tight")
        plt.close(fig)
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
