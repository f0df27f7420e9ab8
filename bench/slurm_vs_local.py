#!/usr/bin/env python3
"""A 16-point sweep through the Slurm backend against the local pool (docs/performance.md,
"Slurm backend").

    python3 bench/slurm_vs_local.py [BUILD_DIR] [--repeats N] [--scene collision|splash]

Needs the single-node cluster of scripts/slurm_local.sh (started, SLURM_CONF or its default
/tmp/saltus-slurm/slurm.conf). For each backend it starts `saltus serve` on a free port with a
fresh data folder (local: --workers 2; slurm: --backend slurm --slurm-cpus-per-job 1, so two
jobs share the 2-CPU node either way), posts the same 16-point sweep (4 x 4: restitution x
speed), and times it from the POST to the sweep's `succeeded`. The scheduling overhead per
job is (wall_slurm - wall_local) x 2 slots / 16 jobs: the slot time Slurm adds to each job
over the local pool (sbatch, slurmctld's scheduling, slurmd's launch, the poll that sees the
end). Each child's span (finished_at - started_at) less its run's own wall_seconds is
reported too; under Slurm it includes the wait in Slurm's queue (started_at is the sbatch).
Appends one JSON line per backend and repeat, and one comparing them, to
bench/results/slurm_vs_local.jsonl, and prints them.
"""
import argparse
import datetime
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

root = Path(__file__).resolve().parent.parent


def http(method, url, body=None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as res:
        return json.loads(res.read())


def seconds(rfc3339):
    return datetime.datetime.strptime(rfc3339, "%Y-%m-%dT%H:%M:%S.%fZ").timestamp()


def run_backend(saltus, backend, scene, work):
    data = work / f"data-{backend}"
    log = open(work / f"serve-{backend}.log", "w")
    args = [saltus, "serve", "--port", "0", "--data", str(data), "--log-level", "warn"]
    args += ["--workers", "2"] if backend == "local" else [
        "--backend", "slurm", "--slurm-cpus-per-job", "1", "--slurm-min-time", "5"]
    daemon = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
    try:
        port = None
        for _ in range(200):
            text = (work / f"serve-{backend}.log").read_text()
            m = re.search(r"listening on http://127.0.0.1:(\d+)", text)
            if m:
                port = int(m.group(1))
                break
            time.sleep(0.05)
        if port is None:
            raise RuntimeError(f"{backend} daemon did not start:\n{text}")
        url = f"http://127.0.0.1:{port}"
        body = {"base": {"scene": scene},
                "axes": {"material.restitution": [0.3, 0.5, 0.7, 0.9]}}
        if scene == "collision":
            body["axes"]["collision.speed"] = [0.25, 0.5, 1.0, 2.0]
        else:
            body["axes"]["impactor.speed"] = [1.0, 1.5, 2.0, 3.1]
        t0 = time.monotonic()
        sweep = http("POST", f"{url}/v1/sweeps", body)
        while sweep["state"] not in ("succeeded", "failed", "cancelled"):
            sweep = http("GET", f"{url}/v1/sweeps/{sweep['id']}?wait=5")
        wall = time.monotonic() - t0
        if sweep["state"] != "succeeded":
            raise RuntimeError(f"{backend} sweep ended {sweep['state']}")
        overheads, runs = [], []
        for child in sweep["children"]:
            job = http("GET", f"{url}/v1/jobs/{child['id']}")
            summary = http("GET", f"{url}/v1/jobs/{child['id']}/summary")
            span = seconds(job["finished_at"]) - seconds(job["started_at"])
            overheads.append(span - summary["wall_seconds"])
            runs.append(summary["wall_seconds"])
        return {"wall_seconds": round(wall, 3), "jobs": len(sweep["children"]),
                "run_seconds_mean": round(statistics.mean(runs), 4),
                "span_less_run_seconds_mean": round(statistics.mean(overheads), 3),
                "span_less_run_seconds_max": round(max(overheads), 3)}
    finally:
        daemon.terminate()
        daemon.wait(timeout=30)
        log.close()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("build", nargs="?", default="build")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--scene", default="collision", choices=["collision", "splash"])
    a = parser.parse_args()
    saltus = str(Path(a.build).resolve() / "cli" / "saltus")
    os.environ.setdefault("SLURM_CONF", os.path.join(
        os.environ.get("SALTUS_SLURM_DIR", "/tmp/saltus-slurm"), "slurm.conf"))
    if subprocess.run(["squeue", "-h"], capture_output=True).returncode != 0:
        sys.exit("no Slurm cluster answers: scripts/slurm_local.sh start (as root)")
    commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    out = root / "bench" / "results" / "slurm_vs_local.jsonl"
    command = "python3 bench/slurm_vs_local.py " + " ".join(sys.argv[1:])
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(a.repeats):
            walls = {}
            for backend in ("local", "slurm"):
                (Path(tmp) / f"r{repeat}").mkdir(exist_ok=True)
                r = run_backend(saltus, backend, a.scene, Path(tmp) / f"r{repeat}")
                walls[backend] = r["wall_seconds"]
                line = {"bench": "slurm_vs_local", "commit": commit, "scene": a.scene,
                        "backend": backend, "repeat": repeat, "points": 16,
                        "concurrency": 2, **r, "load_average_1min": os.getloadavg()[0],
                        "command": command.strip()}
                print(json.dumps(line))
                with open(out, "a") as f:
                    f.write(json.dumps(line) + "\n")
            line = {"bench": "slurm_vs_local", "commit": commit, "scene": a.scene,
                    "figure": "scheduling_overhead", "repeat": repeat,
                    "overhead_per_job_seconds":
                        round((walls["slurm"] - walls["local"]) * 2 / 16, 3),
                    "command": command.strip()}
            print(json.dumps(line))
            with open(out, "a") as f:
                f.write(json.dumps(line) + "\n")


if __name__ == "__main__":
    main()
