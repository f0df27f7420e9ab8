#!/usr/bin/env python3
"""Hysteresis of saltation (claim P13, docs/validation.md "P13, hysteresis"): saturated
saltation at u* = 0.25 m/s on the splash-function bed, then u* ramped down slowly against
the saturation time; per bed, the lowest u* that sustains transport (the summaries'
wind_schedule.lowest_sustained, solver/scenes/saltation_summary.hpp) against the fluid
thresholds u*_ft of Shao & Lu and of Clifton.

Runs through the public job API of a daemon that is already running:

    saltus serve --port 0 --workers 1 --data /tmp/saltus-hysteresis &
    python3 bench/hysteresis.py --server http://127.0.0.1:PORT \\
        --out bench/results/hysteresis.json [--seeds 3] [--cohesions 0 1e-6 1e-5]

A loose bed (cohesion 0) uses the Kok & Renno (2009) splash function; a cohesive bed a
reduced DEM calibration (splash_calibration job, --calibration-* below; its table is passed
by job id, splash_function.calibration_jobs), one table per cohesion, shared by its seeds.
Only the standard library is used.
"""
import argparse
import json
import math
import sys
import time
import urllib.request

SCHEDULE_HOLD = 4.0     # s at u* = 0.25 m/s: the loose bed saturates after about 1.7 s
RAMP_DURATION = 5.0     # s from 0.25 m/s to u_end
TAIL = 0.5              # s at u_end


def request(server, method, path, body=None, token=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(server + path, data=data, method=method)
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", "Bearer " + token)
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read().decode())


def submit(args, config):
    job = request(args.server, "POST", "/v1/jobs", config, args.token)
    return job["id"]


def wait(args, job_id):
    while True:
        job = request(args.server, "GET", f"/v1/jobs/{job_id}?wait=30", None, args.token)
        if job["state"] in ("succeeded", "failed", "cancelled"):
            if job["state"] != "succeeded":
                raise RuntimeError(f"job {job_id} {job['state']}: {json.dumps(job)[:800]}")
            return request(args.server, "GET", f"/v1/jobs/{job_id}/summary", None, args.token)
        time.sleep(1)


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


def mean_and_error(values):
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return {"mean": None, "standard_error": None, "n": 0}
    m = sum(values) / len(values)
    if len(values) < 2:
        return {"mean": m, "standard_error": None, "n": len(values)}
    var = sum((v - m) ** 2 for v in values) / (len(values) - 1)
    return {"mean": m, "standard_error": math.sqrt(var / len(values)), "n": len(values)}


def main():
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
    p.add_argument("--calibration-job", action="append", default=[], metavar="COHESION=ID",
                   help="use this daemon's succeeded splash_calibration job for a cohesion")
    args = p.parse_args()
    known = {float(k): v for k, v in (item.split("=", 1) for item in args.calibration_job)}

    started = time.time()
    beds = []
    for cohesion in args.cohesions:
        cal_id, cal_summary, cal_wall = None, None, 0.0
        if cohesion > 0.0:
            t0 = time.time()
            cal_id = known.get(cohesion) or submit(args, calibration_config(args, cohesion, 1))
            cal_summary = wait(args, cal_id)
            cal_wall = cal_summary.get("wall_seconds", time.time() - t0)
        runs = []
        for seed in range(1, args.seeds + 1):
            t0 = time.time()
            s = wait(args, submit(args, saltation_config(args, cohesion, seed, cal_id)))
            low = s["wind_schedule"]["lowest_sustained"]
            runs.append({
                "seed": seed,
                "wall_seconds": time.time() - t0,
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
               "splash_function": "kok_renno_2009" if cohesion == 0.0 else "reduced DEM calibration",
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
