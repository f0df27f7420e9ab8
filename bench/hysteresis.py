#!/usr/bin/env python3
"""Hysteresis of saltation (claim P13, docs/validation.md "P13, hysteresis"): saturated
saltation at u* = 0.25 m/s on the splash-function bed, then u* ramped down slowly against
the saturation time; per bed, the lowest u* that sustains transport (the summaries'
wind_schedule.lowest_sustained, solver/scenes/saltation_summary.hpp) against the fluid
thresholds u*_ft of Shao & Lu and of Clifton.

Runs through the public job API of a daemon that is already running:

    saltus serve --port 0 --workers 1 --data /tmp/saltus-hysteresis &
    python3 bench/hysteresis.py --server http://127.0.0.1:PORT \\
        --out SET.json [--seeds 3] [--cohesions 0 1e-6 1e-5] [--hold 4 --ramp 20]
    python3 bench/hysteresis.py --merge SET1.json SET2.json ... --out bench/results/hysteresis.json

A loose bed (cohesion 0) uses the Kok & Renno (2009) splash function (--calibrate-loose: a
reduced DEM calibration as the cohesive beds); a cohesive bed a
reduced DEM calibration (splash_calibration job, --calibration-* below; its table is passed
by job id, splash_function.calibration_jobs), one table per cohesion, shared by its seeds.
Only the standard library is used.
"""
import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from job_api import mean_and_error, request, wait  # noqa: E402

SCHEDULE_HOLD = 4.0     # s at u* = 0.25 m/s: the loose bed saturates after about 1.7 s
RAMP_DURATION = 5.0     # s from 0.25 m/s to u_end
TAIL = 0.5              # s at u_end



def submit(args, config):
    job = request(args.server, "POST", "/v1/jobs", config, args.token)
    return job["id"]



def calibration_config(args, cohesion, seed):
    return {"scene": "splash_calibration", "seed": seed,
            "material": {"cohesion": cohesion},
            "realizations": args.calibration_realizations,
            "calibration": {"speeds": args.calibration_speeds,
                            "angles_deg": args.calibration_angles,
                            "beds": args.calibration_beds,
                            "wear_impacts": args.calibration_wear}}


def saltation_config(args, cohesion, seed, calibration_job):
    hold, ramp = args.hold, args.ramp
    config = {"scene": "saltation", "seed": seed, "bed_model": "splash_function",
              "material": {"cohesion": cohesion},
              "bed": {"length": args.box_length * 2e-4, "width": args.box_width * 2e-4},
              "wind": {"shear_velocity": 0.25,
                       "schedule": [{"time": hold, "shear_velocity": 0.25},
                                    {"time": hold + ramp, "shear_velocity": args.u_end}]},
              "numerics": {"duration": hold + ramp + args.tail, "output_interval": 2e-3},
              "output": {"snapshots": False}}
    if calibration_job:
        config["splash_function"] = {"calibration_jobs": [calibration_job]}
    return config



def merge(paths, out_path):
    """One file from several runs of this script: every set, and per bed and ramp rate the
    lowest sustained u*; per bed with two or more rates, its straight-line extrapolation to a
    ramp of rate 0 (the flux lags u* by about T_s, so the value moves linearly with the rate)."""
    sets = [json.load(open(p)) for p in paths]
    rows = []
    for s in sets:
        rate = (0.25 - s["schedule"]["u_end"]) / s["schedule"]["ramp"]
        for bed in s["beds"]:
            rows.append({"cohesion": bed["cohesion"], "splash_function": bed["splash_function"],
                         "ramp_rate": rate,
                         "lowest_sustained_shear_velocity": bed["lowest_sustained_shear_velocity"],
                         "lowest_sustained_by_fraction": bed["lowest_sustained_by_fraction"],
                         "impact_threshold": bed["impact_threshold"],
                         "fragmentation_number": bed["fragmentation_number"],
                         "fluid_threshold": bed["fluid_threshold"],
                         "ratio_to_fluid_threshold": bed.get("ratio_to_fluid_threshold"),
                         "ratio_to_impact_threshold": bed.get("ratio_to_impact_threshold"),
                         "saturated_mass_flux": mean_and_error([r["saturated_mass_flux"] for r in bed["runs"]]),
                         "saturation_length_scaled": mean_and_error([r["saturation_length_scaled"] for r in bed["runs"]]),
                         "fit_r_squared": mean_and_error([r["fit_r_squared"] for r in bed["runs"]]),
                         "wall_seconds_per_run": mean_and_error([r["wall_seconds"] for r in bed["runs"]])})
    extrapolated = []
    for key in sorted({(r["cohesion"], r["splash_function"]) for r in rows}):
        mine = [r for r in rows if (r["cohesion"], r["splash_function"]) == key
                and r["lowest_sustained_shear_velocity"]["mean"] is not None]
        if len({r["ramp_rate"] for r in mine}) < 2:
            continue
        xs = [r["ramp_rate"] for r in mine]
        ys = [r["lowest_sustained_shear_velocity"]["mean"] for r in mine]
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
        steady = my - slope * mx
        fluid = mine[0]["fluid_threshold"]
        extrapolated.append({"cohesion": key[0], "splash_function": key[1], "rates": xs,
                             "lowest": ys, "slope_seconds": slope, "steady_lowest": steady,
                             "steady_ratio_to_fluid_threshold": {k: steady / v for k, v in fluid.items()}})
    out = {"what": sets[0]["what"], "commands": [s["command"] for s in sets], "rows": rows,
           "rate_extrapolation": extrapolated, "sets": sets}
    with open(out_path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    return 0


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--merge":
        p = argparse.ArgumentParser(description="merge runs of bench/hysteresis.py")
        p.add_argument("--merge", nargs="+", required=True)
        p.add_argument("--out", required=True)
        a = p.parse_args()
        return merge(a.merge, a.out)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--server", required=True)
    p.add_argument("--token")
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--cohesions", type=float, nargs="+", default=[0.0, 1e-6, 1e-5])
    p.add_argument("--hold", type=float, default=SCHEDULE_HOLD)
    p.add_argument("--ramp", type=float, default=RAMP_DURATION)
    p.add_argument("--tail", type=float, default=TAIL)
    p.add_argument("--u-end", type=float, default=0.0)
    p.add_argument("--box-length", type=float, default=700.0, help="L_x in <d>")
    p.add_argument("--box-width", type=float, default=40.0, help="L_y in <d>")
    p.add_argument("--calibration-speeds", type=float, nargs="+", default=[0.15, 0.25, 0.5, 1.0, 2.0, 3.1])
    p.add_argument("--calibration-angles", type=float, nargs="+", default=[12.0, 30.0])
    p.add_argument("--calibration-realizations", type=int, default=8)
    p.add_argument("--calibration-beds", type=int, default=4)
    p.add_argument("--calibration-wear", type=int, default=10)
    p.add_argument("--calibrate-loose", action="store_true",
                   help="a reduced DEM calibration for cohesion 0 too, instead of Kok & Renno")
    p.add_argument("--calibration-job", action="append", default=[], metavar="COHESION=ID",
                   help="use this daemon's succeeded splash_calibration job for a cohesion")
    args = p.parse_args()
    known = {float(k): v for k, v in (item.split("=", 1) for item in args.calibration_job)}

    started = time.time()
    beds = []
    for cohesion in args.cohesions:
        cal_id, cal_summary, cal_wall = None, None, 0.0
        calibrated = cohesion > 0.0 or args.calibrate_loose
        if calibrated:
            t0 = time.time()
            cal_id = known.get(cohesion) or submit(args, calibration_config(args, cohesion, 1))
            cal_summary = wait(args.server, cal_id, args.token)
            cal_wall = cal_summary.get("wall_seconds", time.time() - t0)
        runs = []
        for seed in range(1, args.seeds + 1):
            job_id = submit(args, saltation_config(args, cohesion, seed, cal_id))
            s = wait(args.server, job_id, args.token)
            low = s["wind_schedule"]["lowest_sustained"]
            runs.append({
                "seed": seed,
                "job_id": job_id,
                "wall_seconds": s["wall_seconds"],
                "saturated_mass_flux": s.get("saturated_mass_flux"),
                "saturation_length": s.get("saturation_length"),
                "saturation_length_scaled": s.get("saturation_length_scaled"),
                "fit_r_squared": s["fit"]["r_squared"],
                "impact_threshold": s.get("impact_threshold"),
                "fragmentation_number": s.get("fragmentation_number"),
                "fluid_threshold": s["fluid_threshold"],
                "lowest_sustained": low,
            })
            print(json.dumps({"cohesion": cohesion, "seed": seed,
                              "lowest": low.get("lowest_shear_velocity"),
                              "it": s.get("impact_threshold")}), flush=True)
        fluid = runs[0]["fluid_threshold"]
        low = mean_and_error([r["lowest_sustained"].get("lowest_shear_velocity") for r in runs])
        it = mean_and_error([r["impact_threshold"] for r in runs])
        by_fraction = {}
        for k, f in enumerate(runs[0]["lowest_sustained"].get("by_fraction", [])):
            by_fraction[str(f["flux_fraction"])] = mean_and_error(
                [r["lowest_sustained"]["by_fraction"][k].get("lowest_shear_velocity") for r in runs])
        bed = {"cohesion": cohesion,
               "splash_function": "reduced DEM calibration" if calibrated else "kok_renno_2009",
               "calibration_job": cal_id,
               "calibration_wall_seconds": cal_wall,
               "calibration_impacts": (len(cal_summary["calibration"]["impacts"]) if cal_summary else 0),
               "fluid_threshold": fluid,
               "lowest_sustained_shear_velocity": low,
               "lowest_sustained_by_fraction": by_fraction,
               "impact_threshold": it,
               "fragmentation_number": mean_and_error([r["fragmentation_number"] for r in runs]),
               "runs": runs}
        if low["mean"] is not None:
            bed["ratio_to_fluid_threshold"] = {k: low["mean"] / v for k, v in fluid.items()}
            if it["mean"]:
                bed["ratio_to_impact_threshold"] = low["mean"] / it["mean"]
        beds.append(bed)
    out = {"what": "lowest u* that sustains transport on a slow ramp down from saturated "
                   "saltation at 0.25 m/s (splash-function bed); docs/validation.md, P13",
           "command": " ".join(sys.argv),
           "schedule": {"hold": args.hold, "ramp": args.ramp, "tail": args.tail, "u_end": args.u_end},
           "box_d": [args.box_length, args.box_width],
           "calibration": {"speeds": args.calibration_speeds, "angles_deg": args.calibration_angles,
                           "realizations": args.calibration_realizations,
                           "beds": args.calibration_beds, "wear_impacts": args.calibration_wear},
           "wall_seconds": time.time() - started,
           "beds": beds}
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
