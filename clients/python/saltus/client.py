"""Client, Job and Sweep: the REST surface of a Saltus daemon as Python objects."""
import json
import os
import sys
import time

import requests

TERMINAL = ("succeeded", "failed", "cancelled")


class SaltusError(Exception):
    """A problem+json answer of the daemon (RFC 9457).

    status, type, title and detail as sent; errors is the list of {path, message, ...}
    (sweeps add point, values and config_path); pointer is the first error's path (a JSON
    pointer into the submitted document), or None.
    """

    def __init__(self, status, problem):
        self.status = status
        self.problem = problem if isinstance(problem, dict) else {}
        self.type = self.problem.get("type")
        self.title = self.problem.get("title")
        self.detail = self.problem.get("detail", "")
        self.errors = self.problem.get("errors", []) or []
        self.pointer = self.errors[0].get("path") if self.errors else None
        self.point = self.errors[0].get("point") if self.errors else None
        lines = [f"HTTP {status}: {self.title or ''}: {self.detail}".rstrip(": ")]
        for e in self.errors:
            where = e.get("path", "")
            if "point" in e:
                where += f" (point {e['point']})"
            lines.append(f"  {where}: {e.get('message', '')}")
        super().__init__("\n".join(lines))


class Client:
    """A daemon at `url`; `token` is a bearer token when the daemon has a token file."""

    def __init__(self, url="http://127.0.0.1:8080", token=None, timeout=40.0):
        self.url = url.rstrip("/")
        self.timeout = timeout
        self.session = requests.Session()
        token = token or os.environ.get("SALTUS_TOKEN")
        if token:
            self.session.headers["Authorization"] = f"Bearer {token}"

    # ------------------------------------------------------------------ HTTP
    def _request(self, method, path, expect=(200,), **kwargs):
        kwargs.setdefault("timeout", self.timeout)
        r = self.session.request(method, self.url + path, **kwargs)
        if r.status_code not in expect:
            try:
                problem = r.json()
            except ValueError:
                problem = {"title": r.reason, "detail": r.text[:500]}
            raise SaltusError(r.status_code, problem)
        return r

    def _json(self, method, path, expect=(200,), **kwargs):
        return self._request(method, path, expect, **kwargs).json()

    # ------------------------------------------------------------------ jobs
    def submit(self, config, idempotency_key=None):
        """Validates and queues a job config (a dict, or a path to a JSON file); a Job."""
        if isinstance(config, (str, os.PathLike)):
            with open(config) as f:
                config = json.load(f)
        headers = {"Idempotency-Key": f'"{idempotency_key}"'} if idempotency_key else {}
        return Job(self, self._json("POST", "/v1/jobs", (202,), json=config, headers=headers))

    def job(self, job_id):
        return Job(self, self._json("GET", f"/v1/jobs/{job_id}"))

    def jobs(self, state=None, scene=None, limit=50, view="full"):
        """Newest first. view="basic" leaves out each job's config (Job.refresh() fetches it)."""
        params = {"limit": limit, "view": view}
        if state:
            params["state"] = state
        if scene:
            params["scene"] = scene
        return [Job(self, j) for j in self._json("GET", "/v1/jobs", params=params)["jobs"]]

    def cancel(self, job_id):
        """Cancels a job (j_...) or a sweep (s_...)."""
        if str(job_id).startswith("s_"):
            return Sweep(self, self._json("POST", f"/v1/sweeps/{job_id}/cancel", (200, 202)))
        return Job(self, self._json("POST", f"/v1/jobs/{job_id}/cancel", (200, 202)))

    def summary(self, job_id):
        return self._json("GET", f"/v1/jobs/{job_id}/summary")

    def log(self, job_id):
        return self._request("GET", f"/v1/jobs/{job_id}/log").text

    def fetch(self, job_id, out_dir="."):
        """Downloads the job's result.h5 to OUT_DIR/ID.h5 (streamed); returns the path."""
        os.makedirs(out_dir, exist_ok=True)
        path = os.path.join(out_dir, f"{job_id}.h5")
        r = self._request("GET", f"/v1/jobs/{job_id}/result.h5", stream=True)
        with open(path + ".part", "wb") as out:
            for chunk in r.iter_content(1 << 20):
                out.write(chunk)
        os.replace(path + ".part", path)
        return path

    def series(self, job_id, name, out_dir=None):
        """An observable of the job's result.h5 (docs/api.md /observables/<name>) as
        (time, value) numpy arrays, read with h5py; the file is fetched first if needed."""
        import h5py
        import numpy as np

        path = os.path.join(out_dir or ".", f"{job_id}.h5")
        if not os.path.exists(path):
            path = self.fetch(job_id, out_dir or ".")
        with h5py.File(path, "r") as f:
            group = f[f"/observables/{name}"]
            return np.asarray(group["time"]), np.asarray(group["value"])

    # ------------------------------------------------------------------ sweeps
    def sweep(self, sweep_id=None, *, base=None, axes=None, seeds=1, zip=False, name=None,
              idempotency_key=None):
        """With an id: that sweep. Otherwise submits {base, axes, seeds, zip, name}."""
        if sweep_id is not None:
            return Sweep(self, self._json("GET", f"/v1/sweeps/{sweep_id}"))
        if base is None or axes is None:
            raise ValueError("a new sweep needs base and axes")
        body = {"base": base, "axes": axes, "seeds": seeds, "zip": zip}
        if name:
            body["name"] = name
        headers = {"Idempotency-Key": f'"{idempotency_key}"'} if idempotency_key else {}
        return Sweep(self, self._json("POST", "/v1/sweeps", (202,), json=body, headers=headers))

    def submit_sweep(self, request, idempotency_key=None):
        """Submits a whole sweep request (a dict or a path to a JSON file)."""
        if isinstance(request, (str, os.PathLike)):
            with open(request) as f:
                request = json.load(f)
        headers = {"Idempotency-Key": f'"{idempotency_key}"'} if idempotency_key else {}
        return Sweep(self, self._json("POST", "/v1/sweeps", (202,), json=request, headers=headers))

    def sweeps(self, limit=50):
        return [Sweep(self, s) for s in self._json("GET", "/v1/sweeps", params={"limit": limit})["sweeps"]]


def _bar(label, fraction, state, extra=""):
    width = 30
    filled = int(round(fraction * width))
    sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f}%  {state:<10}{extra}   ")
    sys.stderr.flush()


class _Resource:
    def __init__(self, client, data):
        self.client = client
        self.data = data

    @property
    def id(self):
        return self.data["id"]

    @property
    def state(self):
        return self.data["state"]

    @property
    def progress(self):
        return self.data.get("progress", 0.0)

    def done(self):
        return self.state in TERMINAL

    def __getitem__(self, key):
        return self.data[key]

    def __repr__(self):
        return f"<{type(self).__name__} {self.id} {self.state} {100 * self.progress:.0f}%>"

    def wait(self, progress=False, timeout=None, poll=10):
        """Long-polls until the state is final; returns self. TimeoutError after timeout s."""
        start = time.monotonic()
        while True:
            if progress:
                eta = self.data.get("eta_seconds")
                _bar(self.id, self.progress, self.state, f"  eta {eta:.0f} s" if isinstance(eta, (int, float)) else "")
            if self.done():
                break
            if timeout is not None and time.monotonic() - start > timeout:
                raise TimeoutError(f"{self.id} still {self.state} after {timeout} s")
            self.data = self.client._json("GET", f"{self._path}?wait={poll}")
        if progress:
            sys.stderr.write("\n")
        return self

    def refresh(self):
        self.data = self.client._json("GET", self._path)
        return self


class Job(_Resource):
    """A job (docs/api.md "The job object"); data is the last answer of GET /v1/jobs/{id}."""

    @property
    def _path(self):
        return f"/v1/jobs/{self.id}"

    def summary(self):
        return self.client.summary(self.id)

    def fetch(self, out_dir="."):
        return self.client.fetch(self.id, out_dir)

    def series(self, name, out_dir=None):
        return self.client.series(self.id, name, out_dir)

    def log(self):
        return self.client.log(self.id)

    def cancel(self):
        self.data = self.client.cancel(self.id).data
        return self


class Sweep(_Resource):
    """A sweep (docs/sweeps.md); data is the last answer of GET /v1/sweeps/{id}."""

    @property
    def _path(self):
        return f"/v1/sweeps/{self.id}"

    def jobs(self):
        return [self.client.job(c["id"]) for c in self.data["children"]]

    def table_document(self):
        """The whole table: rows (with series), trends, keys, complete."""
        return self.client._json("GET", f"{self._path}/table")

    def table_csv(self):
        return self.client._request("GET", f"{self._path}/table", headers={"Accept": "text/csv"}).text

    def table(self):
        """One row per point, flat: point, the axes, succeeded, expected, <key>.mean,
        <key>.stderr, <key>.count. A pandas DataFrame where pandas is installed, else a list
        of dicts."""
        doc = self.table_document()
        rows = []
        for row in doc["rows"]:
            flat = {"point": row["point"]}
            flat.update(row["axes"])
            flat["succeeded"] = row["succeeded"]
            flat["expected"] = row["expected"]
            for key in doc["keys"]:
                cell = row["values"][key]
                flat[f"{key}.mean"] = cell["mean"]
                flat[f"{key}.stderr"] = cell["stderr"]
                flat[f"{key}.count"] = cell["count"]
            rows.append(flat)
        try:
            import pandas
        except ImportError:
            return rows
        return pandas.DataFrame(rows)

    def cancel(self):
        self.data = self.client.cancel(self.id).data
        return self

    def delete(self):
        self.client._request("DELETE", self._path, (204,))
