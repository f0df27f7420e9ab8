"""The figures of Comola et al. (2019, GRL) from a sweep's table (docs/sweeps.md "Table").

Each function takes the table document (Sweep.table_document() or GET /v1/sweeps/{id}/table)
and returns a matplotlib Figure; save(fig, out_dir, name) writes NAME.svg and NAME.png.
Error bars are the standard error over replicates (seeds) where a point has two or more,
else the child's own standard error over its realizations (splash summaries carry one).

- fig2: splash sweep over cohesion x V_i x theta_i x d_i: N_s/Fr_i, V_s/V_i and V_r/V_i
  against the fragmentation number eta_f, one column per impact parameter.
- fig3: splash sweep: the distribution of V_s/V_i per cohesion (reference marks: the loose
  bed's peak below 0.05 V_i and the highly cohesive bed's near 0.3 V_i, docs/validation.md P6).
- fig4: saltation sweep over cohesion: (a) u_tau,0(t)/u*, (b) u_tau,it/u*_ft against eta_f
  for the Shao-Lu and Clifton fluid thresholds, with the paper's 0.80-0.86 band.
- fig5: saltation sweep: (a) Q against the transport distance with the eq. (6) fit,
  (b) L_s against eta_f on log-log axes with its power-law fit.

    python3 -m saltus.figures SWEEP_ID --out DIR [--url URL] [--token T]

renders every figure the sweep's scene supports. Rendering is headless (Agg).
"""
import argparse
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COHESION = "material.cohesion"
IMPACT_AXES = (("impactor.speed", "V_i (m/s)"), ("impactor.angle_deg", "θ_i (°)"),
               ("impactor.diameter", "d_i (m)"))


def save(fig, out_dir, name):
    """Writes OUT_DIR/NAME.svg and OUT_DIR/NAME.png; returns the two paths."""
    os.makedirs(out_dir, exist_ok=True)
    paths = [os.path.join(out_dir, f"{name}.{ext}") for ext in ("svg", "png")]
    for p in paths:
        fig.savefig(p, dpi=150, bbox_inches="tight")
    plt.close(fig)
    return paths


def _value(row, key):
    """(mean, error) of a summary key at a row; error as described in the module doc."""
    cell = row["values"].get(key)
    if cell is None or cell["mean"] is None:
        return None, None
    if key.endswith(".mean"):  # a statistic with no samples (no ejecta: no V_s) has no mean
        count = row["values"].get(key[: -len(".mean")] + ".count")
        if count is not None and count["mean"] == 0:
            return None, None
    err = cell["stderr"]
    if err is None and key.endswith(".mean"):
        own = row["values"].get(key[: -len(".mean")] + ".stderr")
        err = own["mean"] if own else None
    return cell["mean"], err


def _eta(row):
    eta, _ = _value(row, "fragmentation_number")
    return eta


def _others_at_reference(table, row, free):
    """True when every impact axis except `free` and cohesion has its first value."""
    first = {}
    for r in table["rows"]:
        for k, v in r["axes"].items():
            first.setdefault(k, v)
    return all(v == first[k] for k, v in row["axes"].items() if k not in (free, COHESION))


def _series_by(table, free):
    """Rows grouped by the value of axis `free` (None: one group), the other impact axes
    at their first value; each group sorted by eta_f."""
    groups = {}
    for row in table["rows"]:
        if free is not None and free not in row["axes"]:
            free = None
        if free is not None and not _others_at_reference(table, row, free):
            continue
        if free is None and not _others_at_reference(table, row, None):
            continue
        label = row["axes"].get(free) if free else None
        groups.setdefault(label, []).append(row)
    for rows in groups.values():
        rows.sort(key=lambda r: (_eta(r) is None, _eta(r) or 0))
    return groups


def _errorbar(ax, rows, key, label, **kw):
    xs, ys, es, loose = [], [], [], []
    for r in rows:
        y, e = _value(r, key)
        if y is None:
            continue
        eta = _eta(r)
        if eta is None:  # cohesion 0: eta_f is infinite
            loose.append(y)
            continue
        xs.append(eta)
        ys.append(y)
        es.append(e if e is not None else 0.0)
    if xs:
        line = ax.errorbar(xs, ys, yerr=es, marker="o", capsize=3, label=label, **kw)
        color = line[0].get_color()
    else:
        color = None
    for y in loose:
        ax.axhline(y, ls="--", lw=0.8, color=color or "grey")
    return bool(xs or loose)


def _note_empty(ax, text):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=8,
            color="grey")


def fig2(table):
    """N_s/Fr_i, V_s/V_i and V_r/V_i against eta_f (paper Fig. 2a-i); dashed lines are the
    loose bed (eta_f = inf)."""
    rows_spec = (("splashed_per_froude.mean", "N_s / Fr_i"),
                 ("splash_speed_ratio.mean", "⟨V_s⟩ / V_i"),
                 ("rebound_restitution.mean", "V_r / V_i"))
    fig, axes = plt.subplots(3, 3, figsize=(11, 9), sharex=True, squeeze=False)
    for j, (axis, axis_label) in enumerate(IMPACT_AXES):
        groups = _series_by(table, axis)
        for i, (key, ylabel) in enumerate(rows_spec):
            ax = axes[i][j]
            drawn = False
            for value, rows in groups.items():
                label = f"{axis_label.split(' ')[0]} = {value:g}" if isinstance(value, (int, float)) else "all"
                drawn = _errorbar(ax, rows, key, label) or drawn
            if not drawn:
                _note_empty(ax, f"no {key} in this sweep")
            ax.set_xscale("log")
            if j == 0:
                ax.set_ylabel(ylabel)
            if i == 2:
                ax.set_xlabel("η_f")
            if i == 0:
                ax.set_title(f"varying {axis_label}")
                if drawn:
                    ax.legend(fontsize=7)
    fig.suptitle("Splash statistics against the fragmentation number (Comola et al. 2019, Fig. 2)")
    fig.tight_layout()
    return fig


def fig3(table):
    """Distribution of V_s/V_i per cohesion (paper Fig. 3)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    drawn = False
    for row in table["rows"]:
        if not _others_at_reference(table, row, None):
            continue
        hist = row.get("series", {}).get("splash_speed_histogram")
        if not hist:
            continue
        edges = np.asarray(hist["edges"], dtype=float)
        counts = np.asarray(hist["counts"], dtype=float)
        if counts.sum() <= 0:
            continue
        density = counts / (counts.sum() * np.diff(edges))
        eta = _eta(row)
        label = f"F_φ = {row['axes'].get(COHESION, 0):g} N, η_f = {eta:.3g}" if eta else \
            f"F_φ = {row['axes'].get(COHESION, 0):g} N (loose)"
        ax.stairs(density, edges, label=label)
        drawn = True
    for x, text in ((0.05, "loose peak < 0.05"), (0.3, "cohesive peak ≈ 0.3")):
        ax.axvline(x, ls=":", color="k", lw=0.8)
        ax.text(x, 0.98, text, transform=ax.get_xaxis_transform(), rotation=90, va="top",
                ha="right", fontsize=7)
    if not drawn:
        _note_empty(ax, "no splash_speed_histogram in this sweep")
    else:
        ax.legend(fontsize=7)
    ax.set_xlabel("V_s / V_i")
    ax.set_ylabel("probability density")
    ax.set_title("Ejection speeds (Comola et al. 2019, Fig. 3)")
    fig.tight_layout()
    return fig


def _saltation_rows(table):
    return sorted(table["rows"], key=lambda r: r["axes"].get(COHESION, 0))


def fig4(table):
    """(a) u_tau,0/u* over time per cohesion; (b) u_tau,it/u*_ft against eta_f with the
    paper's 0.80-0.86 band (paper Fig. 4)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    drawn = False
    for row in _saltation_rows(table):
        for s in row.get("series", {}).get("saltation", [])[:1]:
            t = np.asarray(s.get("time", []), dtype=float)
            u = np.asarray(s.get("surface_shear_velocity", []), dtype=float)
            ustar = s.get("shear_velocity") or 1.0
            if len(t) and len(t) == len(u):
                a.plot(t, u / ustar, label=f"F_φ = {row['axes'].get(COHESION, 0):g} N")
                drawn = True
    if drawn:
        a.legend(fontsize=7)
    else:
        _note_empty(a, "no saltation series in this sweep")
    a.set_xlabel("t (s)")
    a.set_ylabel("u_τ,0 / u*")
    a.set_title("(a) surface shear velocity")
    rows = _saltation_rows(table)
    any_b = False
    for key, label in (("threshold_ratio.shao_lu", "Shao & Lu"), ("threshold_ratio.clifton", "Clifton")):
        any_b = _errorbar(b, rows, key, label) or any_b
    b.axhspan(0.80, 0.86, color="orange", alpha=0.3, label="paper: 0.80–0.86 (cohesionless)")
    b.set_xscale("log")
    b.set_xlabel("η_f")
    b.set_ylabel("u_τ,it / u*_ft")
    b.set_title("(b) impact over fluid threshold")
    b.legend(fontsize=7)
    if not any_b:
        _note_empty(b, "no threshold_ratio in this sweep")
    fig.suptitle("Comola et al. 2019, Fig. 4")
    fig.tight_layout()
    return fig


def fig5(table):
    """(a) Q against the transport distance with the eq. (6) fit; (b) L_s against eta_f,
    log-log, with the least-squares power law (paper Fig. 5)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    drawn = False
    for row in _saltation_rows(table):
        for s in row.get("series", {}).get("saltation", [])[:1]:
            x = np.asarray(s.get("transport_distance", s.get("time", [])), dtype=float)
            q = np.asarray(s.get("mass_flux", []), dtype=float)
            if len(x) and len(x) == len(q):
                line, = a.plot(x, q, lw=0.8, label=f"F_φ = {row['axes'].get(COHESION, 0):g} N")
                fit = np.asarray(s.get("fit_mass_flux", []), dtype=float)
                if len(fit) == len(x):
                    a.plot(x, fit, ls="--", color=line.get_color())
                drawn = True
    if drawn:
        a.legend(fontsize=7)
    else:
        _note_empty(a, "no saltation series in this sweep")
    a.set_xlabel("transport distance X (m)")
    a.set_ylabel("Q (kg m⁻¹ s⁻¹); dashed: eq. (6)")
    a.set_title("(a) mass flux and its saturation fit")
    rows = _saltation_rows(table)
    drawn_b = _errorbar(b, rows, "saturation_length", "L_s")
    xs, ys = [], []
    for r in rows:
        y, _ = _value(r, "saturation_length")
        eta = _eta(r)
        if y and eta and y > 0 and eta > 0:
            xs.append(math.log(eta))
            ys.append(math.log(y))
    if len(xs) >= 3:
        slope, intercept = np.polyfit(xs, ys, 1)
        pred = np.polyval([slope, intercept], xs)
        ss_res = float(np.sum((np.asarray(ys) - pred) ** 2))
        ss_tot = float(np.sum((np.asarray(ys) - np.mean(ys)) ** 2))
        r2 = 1 - ss_res / ss_tot if ss_tot > 0 else 1.0
        grid = np.linspace(min(xs), max(xs), 50)
        b.plot(np.exp(grid), np.exp(intercept + slope * grid), "k:",
               label=f"power law: exponent {slope:.2f}, R² = {r2:.2f}")
    b.set_xscale("log")
    b.set_yscale("log")
    b.set_xlabel("η_f")
    b.set_ylabel("L_s (m)")
    b.set_title("(b) saturation length (paper: power law, R² > 0.9)")
    if drawn_b:
        b.legend(fontsize=7)
    else:
        _note_empty(b, "no saturation_length in this sweep")
    fig.suptitle("Comola et al. 2019, Fig. 5")
    fig.tight_layout()
    return fig


FIGURES = {"splash": (("fig2", fig2), ("fig3", fig3)),
           "saltation": (("fig4", fig4), ("fig5", fig5))}


def render_all(table, out_dir):
    """Every figure the table's scene supports (all four for another scene); the paths."""
    chosen = FIGURES.get(table.get("scene"), FIGURES["splash"] + FIGURES["saltation"])
    paths = []
    for name, draw in chosen:
        paths += save(draw(table), out_dir, name)
    return paths


def main(argv=None):
    from .client import Client

    p = argparse.ArgumentParser(prog="python3 -m saltus.figures", description=__doc__.split("\n")[0])
    p.add_argument("sweep_id")
    p.add_argument("--out", default=".", help="folder for the SVG and PNG files")
    p.add_argument("--url", default=os.environ.get("SALTUS_SERVER", "http://127.0.0.1:8080"))
    p.add_argument("--token", default=os.environ.get("SALTUS_TOKEN"))
    args = p.parse_args(argv)
    table = Client(args.url, args.token).sweep(args.sweep_id).table_document()
    for path in render_all(table, args.out):
        print(path)
    if not table.get("complete", True):
        print("note: the sweep is partial; the figures show the points that have finished")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
