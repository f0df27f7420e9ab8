#!/usr/bin/env python3
"""Comola et al. (2019) Figs. 4 and 5 from the eta_f sweep (bench/eta_f_sweep.py;
docs/validation.md, "The eta_f sweep").

First, with --jobs-dir (the daemon's data folder's jobs/), each cohesion's first-seed time
series (u_tau,0, Q) are read from its result.h5, thinned to --every s, and stored in the
sweep JSON (so that the figures need the JSON only). Then the JSON is turned into a
sweep-table document and drawn with the Python client's own figures (clients/python/saltus/
figures.py: fig4 with the 0.80-0.86 band, fig5 with the fitted power law), plus Q_s/Q_s,inf
against eta_f:

    /usr/bin/python3 bench/figs45.py --sweep bench/results/eta_f_sweep.json \\
        [--jobs-dir DATA/jobs] [--figures bench/results]

writes bench/results/figs45_fig4.svg, figs45_fig5.svg and figs45_flux.svg. Needs
python3-matplotlib, python3-numpy and (with --jobs-dir) python3-h5py.
"""
import argparse
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "clients", "python"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
matplotlib.rcParams["svg.fonttype"] = "none"  # text stays text in the SVGs
import matplotlib.pyplot as plt  # noqa: E402

from saltus import figures  # noqa: E402


def add_series(doc, jobs_dir, every):
    import h5py
    for bed in doc["beds"]:
        if not bed["runs"]:
            continue
        run = min(bed["runs"], key=lambda r: r["seed"])
        with h5py.File(os.path.join(jobs_dir, run["job_id"], "result.h5"), "r") as f:
            o = f["observables"]
            t = o["mass_flux"]["time"][...]
            q = o["mass_flux"]["value"][...]
            u = o["surface_shear_velocity"]["value"][...]
            v = o["cloud_velocity"]["value"][...]
        step = max(1, int(round(every / (t[1] - t[0])))) if len(t) > 1 else 1
        distance, x = [], 0.0
        for k in range(len(t)):  # X = integral of V_p dt, the transport distance of eq. (6)
            x += float(v[k]) * (float(t[k]) - (float(t[k - 1]) if k else 0.0))
            distance.append(x)
        bed["series"] = {"seed": run["seed"], "time": [float(a) for a in t[::step]],
                         "mass_flux": [float(a) for a in q[::step]],
                         "surface_shear_velocity": [float(a) for a in u[::step]],
                         "transport_distance": distance[::step], "shear_velocity": 0.25}


def cell(stat):
    return {"mean": stat.get("mean"), "stderr": stat.get("standard_error")}


def as_table(doc):
    rows = []
    for bed in doc["beds"]:
        values = {"saturation_length": cell(bed.get("saturation_length_m", {})),
                  "fragmentation_number": cell(bed.get("fragmentation_number", {})),
                  "saturated_mass_flux": cell(bed.get("saturated_mass_flux", {})),
                  "flux_over_loose": cell(bed.get("flux_over_loose", {}))}
        for k, v in bed.get("threshold_ratio", {}).items():
            values[f"threshold_ratio.{k}"] = cell(v)
        row = {"axes": {figures.COHESION: bed["cohesion"]}, "values": values}
        if "series" in bed:
            row["series"] = {"saltation": [bed["series"]]}
        rows.append(row)
    return {"scene": "saltation", "rows": rows}


def flux_figure(table):
    fig, ax = plt.subplots(figsize=(5.5, 4))
    rows = figures._saltation_rows(table)
    figures._errorbar(ax, rows, "flux_over_loose", "Q_s / Q_s,∞ (dashed: the loose bed, 1)")
    ax.set_xscale("log")
    ax.set_xlabel("η_f")
    ax.set_ylabel("Q_s / Q_s,∞")
    ax.set_title("saturated flux against η_f (paper Fig. 5a inset)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sweep", default=os.path.join(HERE, "results", "eta_f_sweep.json"))
    p.add_argument("--jobs-dir")
    p.add_argument("--every", type=float, default=0.02, help="s between stored series samples")
    p.add_argument("--figures", default=os.path.join(HERE, "results"))
    args = p.parse_args()
    with open(args.sweep) as f:
        doc = json.load(f)
    for bed in doc["beds"]:  # L_s in metres, as figures.fig5 draws it
        bed["saturation_length_m"] = _mean_of(bed["runs"], "saturation_length")
    if args.jobs_dir:
        add_series(doc, args.jobs_dir, args.every)
        for bed in doc["beds"]:
            bed.pop("saturation_length_m", None)
        with open(args.sweep, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
        for bed in doc["beds"]:
            bed["saturation_length_m"] = _mean_of(bed["runs"], "saturation_length")
    table = as_table(doc)
    for name, draw in (("figs45_fig4", figures.fig4), ("figs45_fig5", figures.fig5),
                       ("figs45_flux", flux_figure)):
        fig = draw(table)
        path = os.path.join(args.figures, name + ".svg")
        fig.savefig(path, bbox_inches="tight")
        plt.close(fig)
        print(path)
    return 0


def _mean_of(runs, key):
    values = [r[key] for r in runs if isinstance(r.get(key), (int, float))]
    if not values:
        return {"mean": None, "standard_error": None}
    m = sum(values) / len(values)
    se = (sum((v - m) ** 2 for v in values) / (len(values) - 1) / len(values)) ** 0.5 \
        if len(values) > 1 else None
    return {"mean": m, "standard_error": se}


if __name__ == "__main__":
    sys.exit(main())
