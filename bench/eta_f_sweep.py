#!/usr/bin/env python3
"""The eta_f sweep of the paper's saltation scene on the splash-function bed (Comola et al.
2019 Figs. 4b and 5; docs/validation.md, "The eta_f sweep"): per bed cohesion, one reduced
DEM splash calibration (bench/hysteresis.py's grid), then saltation at u* = 0.25 m/s on the
splash-function bed of that table, the paper's 700 x 40 <d> box, several seeds. Per
cohesion, means and standard errors over the seeds of u_tau,it, u_tau,it/u*_ft (Shao-Lu,
Clifton), Q_s, Q_s/Q_s,inf (the loose bed's), L_s/(s <d>), V_p and eta_f, and whether each
run saturated (the eq. (6) fit's R^2 >= 0.95 and V_p times the run's duration >= 3 L_s).
A log-log fit of L_s/(s <d>) against eta_f over the cohesive beds gives the exponent and R^2.

Runs through the public job API of a daemon that is already running; resumable (finished
calibrations and runs in --out are kept):

    saltus serve --port 0 --workers 2 --data /tmp/saltus-eta-f &
    python3 bench/eta_f_sweep.py --server http://127.0.0.1:PORT \\
        --out bench/results/eta_f_sweep.json [--seeds 3] [--duration 10]

Only the standard library is used.
"""
import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from job_api import mean_and_error, request, wait  # noqa: E402

COHESIONS = [0.0, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3]





def calibration_config(args, cohesion):
    return {"scene": "splash_calibration", "seed": 1, "material": {"cohesion": cohesion},
            "realizations": args.calibration_realizations,
            "calibration": {"speeds": args.calibration_speeds,
                            "angles_deg": args.calibration_angles,
                            "beds": args.calibration_beds,
                            "wear_impacts": args.calibration_wear}}


def saltation_config(args, cohesion, seed, calibration_job):
    return {"scene": "saltation", "seed": seed, "bed_model": "splash_function",
            "material": {"cohesion": cohesion},
            "bed": {"length": args.box_length * 2e-4, "width": args.box_width * 2e-4},
            "wind": {"shear_velocity": 0.25},
            "splash_function": {"calibration_jobs": [calibration_job]},
            "numerics": {"duration": args.duration, "output_interval": 2e-3},
            "output": {"snapshots": False}}


def run_row(summary, job_id, seed, duration):
    fit = summary.get("fit", {})
    ls = summary.get("saturation_length")
    vp = summary.get("cloud_velocity")
    travelled = vp * duration if isinstance(vp, (int, float)) else None
    return {"seed": seed, "job_id": job_id, "wall_seconds": summary.get("wall_seconds"),
            "fit_converged": fit.get("converged"), "fit_r_squared": fit.get("r_squared"),
            "saturated_mass_flux": summary.get("saturated_mass_flux"),
            "saturation_length": ls,
            "saturation_length_scaled": summary.get("saturation_length_scaled"),
            "impact_threshold": summary.get("impact_threshold"),
            "threshold_ratio": summary.get("threshold_ratio"),
            "fluid_threshold": summary.get("fluid_threshold"),
            "fragmentation_number": summary.get("fragmentation_number"),
            "particle_speed": vp,
            "travel_over_saturation_length": (travelled / ls) if travelled and ls else None,
            "saturated": bool(fit.get("converged")) and (fit.get("r_squared") or 0) >= 0.95 and
                         bool(travelled and ls and travelled >= 3 * ls)}


def log_log_fit(xs, ys):
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if x and y and x > 0 and y > 0]
    if len(pts) < 3:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    sxy = sum((p[0] - mx) * (p[1] - my) for p in pts)
    slope = sxy / sxx
    ss_res = sum((p[1] - (my + slope * (p[0] - mx))) ** 2 for p in pts)
    ss_tot = sum((p[1] - my) ** 2 for p in pts)
    return {"exponent": slope, "prefactor": math.exp(my - slope * mx),
            "r_squared": 1 - ss_res / ss_tot if ss_tot > 0 else None, "points": len(pts)}


def summarize(doc):
    loose = next((b for b in doc["beds"] if b["cohesion"] == 0.0), None)
    q_inf = mean_and_error([r["saturated_mass_flux"] for r in loose["runs"]])["mean"] \
        if loose else None
    for b in doc["beds"]:
        runs = b["runs"]
        b["saturated_mass_flux"] = mean_and_error([r["saturated_mass_flux"] for r in runs])
        b["flux_over_loose"] = mean_and_error(
            [r["saturated_mass_flux"] / q_inf if q_inf and r["saturated_mass_flux"] else None
             for r in runs])
        b["saturation_length_scaled"] = mean_and_error([r["saturation_length_scaled"] for r in runs])
        b["impact_threshold"] = mean_and_error([r["impact_threshold"] for r in runs])
        b["fragmentation_number"] = mean_and_error([r["fragmentation_number"] for r in runs])
        b["particle_speed"] = mean_and_error([r["particle_speed"] for r in runs])
        b["fit_r_squared"] = mean_and_error([r["fit_r_squared"] for r in runs])
        b["saturated_runs"] = sum(1 for r in runs if r["saturated"])
        ratios = {}
        for r in runs:
            for k, v in (r["threshold_ratio"] or {}).items():
                ratios.setdefault(k, []).append(v)
        b["threshold_ratio"] = {k: mean_and_error(v) for k, v in ratios.items()}
    cohesive = [b for b in doc["beds"] if b["cohesion"] > 0.0]
    doc["saturation_length_power_law"] = log_log_fit(
        [b["fragmentation_number"]["mean"] for b in cohesive],
        [b["saturation_length_scaled"]["mean"] for b in cohesive])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--server", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--duration", type=float, default=10.0, help="simulated s at u* = 0.25 m/s")
    p.add_argument("--cohesions", type=float, nargs="+", default=COHESIONS)
    p.add_argument("--box-length", type=float, default=700.0, help="L_x in <d>")
    p.add_argument("--box-width", type=float, default=40.0, help="L_y in <d>")
    p.add_argument("--calibration-speeds", type=float, nargs="+",
                   default=[0.15, 0.25, 0.5, 1.0, 2.0, 3.1])
    p.add_argument("--calibration-angles", type=float, nargs="+", default=[12.0, 30.0])
    p.add_argument("--calibration-realizations", type=int, default=8)
    p.add_argument("--calibration-beds", type=int, default=4)
    p.add_argument("--calibration-wear", type=int, default=10)
    args = p.parse_args()
    doc = {"what": "the eta_f sweep of saltation at u* = 0.25 m/s on the splash-function bed of "
                   "reduced DEM calibrations (docs/validation.md, 'The eta_f sweep')",
           "command": " ".join(sys.argv), "duration": args.duration, "seeds": args.seeds,
           "box_d": [args.box_length, args.box_width],
           "calibration": {"speeds": args.calibration_speeds, "angles_deg": args.calibration_angles,
                           "realizations": args.calibration_realizations,
                           "beds": args.calibration_beds, "wear_impacts": args.calibration_wear},
           "beds": []}
    if os.path.exists(args.out):
        with open(args.out) as f:
            doc = json.load(f)
    started = time.time()

    def save():
        summarize(doc)
        with open(args.out, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")

    beds = {b["cohesion"]: b for b in doc["beds"]}
    # Every calibration first (they run side by side), then every saltation run.
    for c in args.cohesions:
        if c not in beds:
            job = request(args.server, "POST", "/v1/jobs", calibration_config(args, c))["id"]
            beds[c] = {"cohesion": c, "calibration_job": job, "runs": []}
            doc["beds"].append(beds[c])
    save()
    pending = []
    for c in args.cohesions:
        b = beds[c]
        if "calibration_wall_seconds" not in b:
            cal = wait(args.server, b["calibration_job"])
            b["calibration_wall_seconds"] = cal.get("wall_seconds")
            b["calibration_impacts"] = len(cal["calibration"]["impacts"])
            save()
        done = {r["seed"] for r in b["runs"]}
        for seed in range(1, args.seeds + 1):
            if seed not in done:
                job = request(args.server, "POST", "/v1/jobs",
                              saltation_config(args, c, seed, b["calibration_job"]))["id"]
                pending.append((c, seed, job))
    for c, seed, job in pending:
        s = wait(args.server, job)
        beds[c]["runs"].append(run_row(s, job, seed, args.duration))
        beds[c]["runs"].sort(key=lambda r: r["seed"])
        print(json.dumps({"cohesion": c, "seed": seed,
                          "L_s_scaled": s.get("saturation_length_scaled"),
                          "ratio": s.get("threshold_ratio"),
                          "r2": s.get("fit", {}).get("r_squared")}), flush=True)
        save()
    doc["wall_seconds"] = doc.get("wall_seconds", 0.0) + time.time() - started
    save()
    return 0


if __name__ == "__main__":
    sys.exit(main())
