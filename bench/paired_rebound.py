#!/usr/bin/env python3
"""Impact-by-impact rebound differences between splash jobs that strike the same spots.

Two splash jobs with the same seed on the same deposit (cohesion 0 against a bonded bed of
the same packing, or one sticky deposit at several F_phi) strike the same spots. The spread
of V_r/V_i from spot to spot is common to both, so their rebounds are compared realization
by realization, over the realizations where the impactor rebounded from both.

    /usr/bin/python3 bench/paired_rebound.py BASE/result.h5 OTHER/result.h5 [MORE/result.h5 ...]

prints, for each job after the first, the mean paired difference in V_r/V_i (that job minus
the first), its standard error, and in how many impacts it was higher. It refuses jobs whose
impacts did not start the same way (first contact more than 1e-3 <d> higher or lower:
another spot or another bed).
"""
import json
import math
import sys

import h5py


def rebounds(path):
    with h5py.File(path, "r") as f:
        config = json.loads(f["parameters"].attrs["config_json"])
        r = f["splash/rebound"]
        rows = {int(k): (float(s), bool(ok), float(h))
                for k, s, ok, h in zip(r["realization"], r["speed"], r["rebounded"],
                                       r["contact_height"])}
    return config["impactor"]["speed"], config["material"]["diameter_mean"], rows


def main(paths):
    if len(paths) < 2:
        sys.exit(__doc__)
    speed, diameter, base = rebounds(paths[0])
    for path in paths[1:]:
        other_speed, _, other = rebounds(path)
        if other_speed != speed or other.keys() != base.keys():
            sys.exit(f"{path}: another impact speed or other realizations than {paths[0]}")
        d = []
        for k, (s, ok, h) in sorted(base.items()):
            s2, ok2, h2 = other[k]
            # Deposits settled with and without bonds differ by ~1e-7 m (5e-4 <d>).
            if abs(h - h2) > 1e-3 * diameter:
                sys.exit(f"{path}: realization {k} first touched the bed elsewhere")
            if ok and ok2:
                d.append((s2 - s) / speed)
        n = len(d)
        mean = sum(d) / n
        se = math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1) / n) if n > 1 else float("nan")
        higher = sum(x > 0 for x in d)
        print(f"{path}: V_r/V_i minus {paths[0]}: {mean:+.4f} +- {se:.4f} "
              f"over {n} impacts, higher in {higher}")


if __name__ == "__main__":
    main(sys.argv[1:])
