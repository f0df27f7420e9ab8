"""The few calls of Saltus's public job API that the bench scripts share (docs/api.md), and
the mean with its standard error. Only the standard library is used."""
import json
import math
import time
import urllib.request


def request(server, method, path, body=None, token=None):
    """One JSON request; the decoded JSON answer."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(server + path, data=data, method=method)
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", "Bearer " + token)
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read().decode())


def wait(server, job_id, token=None):
    """Long-polls a job until it ends; its summary, or RuntimeError when it did not succeed."""
    while True:
        job = request(server, "GET", f"/v1/jobs/{job_id}?wait=30", None, token)
        if job["state"] in ("succeeded", "failed", "cancelled"):
            if job["state"] != "succeeded":
                raise RuntimeError(f"job {job_id} {job['state']}: {json.dumps(job)[:800]}")
            return request(server, "GET", f"/v1/jobs/{job_id}/summary", None, token)
        time.sleep(1)


def mean_and_error(values):
    """Mean, standard error and count of the finite values (None where undefined)."""
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return {"mean": None, "standard_error": None, "n": 0}
    m = sum(values) / len(values)
    if len(values) < 2:
        return {"mean": m, "standard_error": None, "n": len(values)}
    var = sum((v - m) ** 2 for v in values) / (len(values) - 1)
    return {"mean": m, "standard_error": math.sqrt(var / len(values)), "n": len(values)}
