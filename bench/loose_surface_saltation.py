#!/usr/bin/env python3
"""The loose bed's saltation numbers against its surface (docs/validation.md, "Loose-bed
numbers outside their ranges"): a reduced DEM splash calibration of the cohesionless bed on
each surface (bed.surface deposited and levelled, docs/model.md §10), then saltation at
u* = 0.25 m/s on the splash-function bed of each table, the paper's 700 x 40 <d> box. Per
surface: the calibration's rebound (e, rebound probability, ejecta per impact) and the
saltation's u_tau,it / u*_ft (Shao-Lu, Clifton), L_s / (s <d>), Q_s and V_p, means and
standard errors over the seeds.

Runs through the public job API of a daemon that is already running:

    saltus serve --port 0 --workers 2 --data /tmp/saltus-loose-surface &
    python3 bench/loose_surface_saltation.py --server http://127.0.0.1:PORT \\
        --out bench/results/loose_surface_saltation.json [--seeds 2] [--duration 4]

The calibration grid is bench/hysteresis.py's reduced one. Only the standard library is used.
"""
import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from job_api import mean_and_error, request, wait  # noqa: E402

SURFACES = ("deposited", "levelled")





def calibration_config(args, surface):
    return {"scene": "splash_calibration", "seed": 1,
            "material": {"cohesion": 0.0}, "bed": {"surface": surface},
            "realizations": args.calibration_realizations,
            "calibration": {"speeds": args.calibration_speeds,
                            "angles_deg": args.calibration_angles,
                            "beds": args.calibration_beds,
                            "wear_impacts": args.calibration_wear}}


def saltation_config(args, seed, calibration_job):
    return {"scene": "saltation", "seed": seed, "bed_model": "splash_function",
            "material": {"cohesion": 0.0},
            "bed": {"length": args.box_length * 2e-4, "width": args.box_width * 2e-4},
            "wind": {"shear_velocity": 0.25},
            "splash_function": {"calibration_jobs": [calibration_job]},
            "numerics": {"duration": args.duration, "output_interval": 2e-3},
            "output": {"snapshots": False}}


def calibration_rebound(summary):
    """Per impact speed of the table: rebound restitution V_r/V_i over the rebounds, rebound
    probability, ejecta per impact and the rebound angle."""
    rows = summary["calibration"]["impacts"]
    out = {"impacts": len(rows), "by_speed": {}}
    for speed in sorted({r["impact_speed"] for r in rows}):
        mine = [r for r in rows if r["impact_speed"] == speed]
        up = [r for r in mine if r.get("rebounded")]
        out["by_speed"][str(speed)] = {
            "impacts": len(mine),
            "rebound_probability": len(up) / len(mine),
            "rebound_restitution": mean_and_error([r["rebound_speed"] / speed for r in up]),
            "rebound_angle_deg": mean_and_error([r["rebound_angle_deg"] for r in up]),
            "ejecta_per_impact": mean_and_error([float(len(r["ejecta"])) for r in mine])}
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--server", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--duration", type=float, default=4.0)
    p.add_argument("--box-length", type=float, default=700.0, help="L_x in <d>")
    p.add_argument("--box-width", type=float, default=40.0, help="L_y in <d>")
    p.add_argument("--calibration-speeds", type=float, nargs="+",
                   default=[0.15, 0.25, 0.5, 1.0, 2.0, 3.1])
    p.add_argument("--calibration-angles", type=float, nargs="+", default=[12.0, 30.0])
    p.add_argument("--calibration-realizations", type=int, default=8)
    p.add_argument("--calibration-beds", type=int, default=4)
    p.add_argument("--calibration-wear", type=int, default=10)
    args = p.parse_args()
    started = time.time()
    calibrations = {s: request(args.server, "POST", "/v1/jobs", calibration_config(args, s))["id"]
                    for s in SURFACES}
    beds = []
    for surface in SURFACES:
        cal = wait(args.server, calibrations[surface])
        jobs = [request(args.server, "POST", "/v1/jobs",
                        saltation_config(args, seed, calibrations[surface]))["id"]
                for seed in range(1, args.seeds + 1)]
        runs = []
        for seed, job_id in zip(range(1, args.seeds + 1), jobs):
            s = wait(args.server, job_id)
            runs.append({"seed": seed, "job_id": job_id, "wall_seconds": s.get("wall_seconds"),
                         "fit_converged": s["fit"].get("converged"),
                         "fit_r_squared": s["fit"].get("r_squared"),
                         "saturated_mass_flux": s.get("saturated_mass_flux"),
                         "saturation_length_scaled": s.get("saturation_length_scaled"),
                         "impact_threshold": s.get("impact_threshold"),
                         "threshold_ratio": s.get("threshold_ratio"),
                         "particle_speed": s.get("cloud_velocity"),
                         "fluid_threshold": s.get("fluid_threshold")})
            print(json.dumps({"surface": surface, "seed": seed,
                              "L_s_scaled": runs[-1]["saturation_length_scaled"],
                              "ratio": runs[-1]["threshold_ratio"]}), flush=True)
        ratios = {}
        for r in runs:
            for k, v in (r["threshold_ratio"] or {}).items():
                ratios.setdefault(k, []).append(v)
        beds.append({"surface": surface, "calibration_job": calibrations[surface],
                     "calibration_wall_seconds": cal.get("wall_seconds"),
                     "calibration": calibration_rebound(cal),
                     "saturation_length_scaled": mean_and_error(
                         [r["saturation_length_scaled"] for r in runs]),
                     "saturated_mass_flux": mean_and_error([r["saturated_mass_flux"] for r in runs]),
                     "impact_threshold": mean_and_error([r["impact_threshold"] for r in runs]),
                     "threshold_ratio": {k: mean_and_error(v) for k, v in ratios.items()},
                     "particle_speed": mean_and_error(
                         [r["particle_speed"] if isinstance(r["particle_speed"], (int, float))
                          else None for r in runs]),
                     "runs": runs})
    out = {"what": "loose-bed saltation on the splash-function bed of a reduced DEM calibration, "
                   "deposited against levelled bed surface (docs/validation.md)",
           "command": " ".join(sys.argv), "seeds": args.seeds, "duration": args.duration,
           "box_d": [args.box_length, args.box_width],
           "calibration": {"speeds": args.calibration_speeds, "angles_deg": args.calibration_angles,
                           "realizations": args.calibration_realizations,
                           "beds": args.calibration_beds, "wear_impacts": args.calibration_wear},
           "wall_seconds": time.time() - started, "beds": beds}
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
