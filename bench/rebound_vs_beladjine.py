#!/usr/bin/env python3
"""The loose bed's rebound against Beladjine et al. (2007), through `saltus run` (scene splash).

Beladjine et al. (2007, Phys. Rev. E 75, 061305) shot 6 mm beads at about 26 m/s into a
3-D packing of equal beads, V_i ~ 107 sqrt(g d), at theta_i = 10-90 deg, and fit
    e   = V_r / V_i        = 0.87 - 0.72 sin(theta_i)
    e_z = V_r,z / |V_i,z|  = 0.30 / sin(theta_i) - 0.15
(docs/model.md §10.4). This runs splash jobs (cohesion 0) at the same V_i / sqrt(g<d>) on a
monodisperse and on the default polydisperse bed at theta_i = 10, 20, 30, 40 deg, and
records e, e_z and the rebound angle over the rebounding impacts, with standard errors,
against the fits. Resumable: points already in --out are kept and skipped.

    /usr/bin/python3 bench/rebound_vs_beladjine.py [--saltus build/cli/saltus]
        [--realizations 20] [--out bench/results/rebound_vs_beladjine.json]
"""
import argparse
import json
import math
import os
import subprocess
import tempfile
import time

import h5py

ANGLES = [10.0, 20.0, 30.0, 40.0]
BEDS = {"monodisperse": 0.0, "polydisperse": 5.0e-5}  # material.diameter_std (m)
DIAMETER, GRAVITY = 2.0e-4, 9.81
# The splash scene's rebound (docs/model.md): out of contact, bottom at h + <d> or above,
# having left its last contact rising. Points without this key were measured when an
# impactor that left its last contact above the line moving down also counted.
REBOUND_RULE = "rising"
SPEED_IN_SQRT_GD = 26.0 / math.sqrt(GRAVITY * 6.0e-3)  # Beladjine's 26 m/s on 6 mm beads


def fit_e(theta):
    return 0.87 - 0.72 * math.sin(math.radians(theta))


def fit_ez(theta):
    return 0.30 / math.sin(math.radians(theta)) - 0.15


def mean_se(values):
    n = len(values)
    if n == 0:
        return None, None
    m = sum(values) / n
    se = math.sqrt(sum((x - m) ** 2 for x in values) / (n - 1) / n) if n > 1 else None
    return m, se


def run_point(saltus, bed, std, theta, realizations, speed, threads, spin_ratio, friction,
              youngs, surface):
    material = {"diameter_mean": DIAMETER, "diameter_std": std, "cohesion": 0.0}
    if friction is not None:
        material["friction"] = friction
    if youngs is not None:
        material["youngs_modulus"] = youngs
    config = {"scene": "splash", "seed": 7, "realizations": realizations,
              "material": material, "bed": {"surface": surface},
              "impactor": {"speed": speed, "angle_deg": theta, "diameter": DIAMETER,
                           "spin_ratio": spin_ratio},
              "numerics": {"threads": threads}, "output": {"snapshots": False}}
    with tempfile.TemporaryDirectory() as out:
        path = os.path.join(out, "config.json")
        with open(path, "w") as f:
            json.dump(config, f)
        start = time.time()
        p = subprocess.run([saltus, "run", path, "--out", os.path.join(out, "run"), "--quiet"],
                           capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(f"{bed} {theta}: saltus run failed: {p.stdout}{p.stderr}")
        wall = time.time() - start
        with open(os.path.join(out, "run", "summary.json")) as f:
            summary = json.load(f)
        with h5py.File(os.path.join(out, "run", "result.h5"), "r") as f:
            r = f["splash/rebound"]
            rows = list(zip(r["rebounded"][...], r["speed"][...], r["angle_deg"][...],
                            r["vertical_restitution"][...]))
    e = [s / speed for ok, s, a, z in rows if ok]
    # V_r,z / |V_i,z| from the rebound speed and elevation.
    ez = [s * math.sin(math.radians(a)) / (speed * math.sin(math.radians(theta)))
          for ok, s, a, z in rows if ok]
    angle = [float(a) for ok, s, a, z in rows if ok]
    point = {"bed": bed, "diameter_std": std, "theta_deg": theta, "speed": speed,
             "spin_ratio": spin_ratio, "friction": friction, "youngs_modulus": youngs,
             "surface": surface, "rebound_rule": REBOUND_RULE,
             "realizations": realizations, "rebounds": len(e), "wall_seconds": round(wall, 1),
             "bed_porosity": summary.get("bed", {}).get("porosity"),
             "splashed_count": summary["splashed_count"],
             "fit_e": round(fit_e(theta), 4), "fit_e_z": round(fit_ez(theta), 4)}
    for key, values in (("e", e), ("e_z", ez), ("rebound_angle_deg", angle)):
        m, se = mean_se(values)
        point[key] = {"mean": m, "stderr": se}
    point["e_minus_fit"] = point["e"]["mean"] - fit_e(theta) if e else None
    point["e_z_minus_fit"] = point["e_z"]["mean"] - fit_ez(theta) if ez else None
    return point


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--saltus", default="build/cli/saltus")
    ap.add_argument("--realizations", type=int, default=20)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--beds", nargs="*", default=list(BEDS))
    ap.add_argument("--angles", nargs="*", type=float, default=ANGLES)
    ap.add_argument("--spin-ratio", type=float, default=0.0,
                    help="impactor.spin_ratio (a candidate: the impactor's spin)")
    ap.add_argument("--friction", type=float, default=None,
                    help="material.friction (a candidate; default the contract's 0.5)")
    ap.add_argument("--youngs-modulus", type=float, default=None,
                    help="material.youngs_modulus (a candidate; default the contract's 1e7 Pa)")
    ap.add_argument("--surface", default="deposited", choices=("deposited", "levelled"),
                    help="bed.surface (a candidate: the surface a ruler levels)")
    ap.add_argument("--out", default="bench/results/rebound_vs_beladjine.json")
    args = ap.parse_args()
    speed = round(SPEED_IN_SQRT_GD * math.sqrt(GRAVITY * DIAMETER), 3)
    doc = {"reference": "Beladjine et al. 2007: e = 0.87 - 0.72 sin(theta_i), "
                        "e_z = 0.30 / sin(theta_i) - 0.15, V_i = 26 m/s on 6 mm beads",
           "speed_in_sqrt_gd": round(SPEED_IN_SQRT_GD, 1), "points": []}
    if os.path.exists(args.out):
        with open(args.out) as f:
            doc = json.load(f)
    done = {(p["bed"], p["theta_deg"], p["realizations"], p.get("spin_ratio", 0.0),
             p.get("friction"), p.get("youngs_modulus"), p.get("surface", "deposited"),
             p.get("rebound_rule")) for p in doc["points"]}
    for bed in args.beds:
        for theta in args.angles:
            if (bed, theta, args.realizations, args.spin_ratio, args.friction,
                    args.youngs_modulus, args.surface, REBOUND_RULE) in done:
                continue
            point = run_point(args.saltus, bed, BEDS[bed], theta, args.realizations, speed,
                              args.threads, args.spin_ratio, args.friction,
                              args.youngs_modulus, args.surface)
            doc["points"].append(point)
            keys = ("bed", "theta_deg", "spin_ratio", "friction", "youngs_modulus", "surface",
                    "rebounds", "e", "e_z", "rebound_angle_deg", "fit_e", "fit_e_z",
                    "wall_seconds")
            print(json.dumps({k: point[k] for k in keys}), flush=True)
            with open(args.out, "w") as f:
                json.dump(doc, f, indent=1)
                f.write("\n")


if __name__ == "__main__":
    main()
