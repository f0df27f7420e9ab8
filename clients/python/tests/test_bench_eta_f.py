"""bench/eta_f_sweep.py's per-cohesion statistics and power law, and bench/figs45.py's
figures, on a sweep document whose numbers are known in closed form."""
import importlib.util
import json
import math
import os
import pathlib
import subprocess
import sys

import pytest

SOURCE = pathlib.Path(os.environ.get("SALTUS_SOURCE_DIR",
                                     pathlib.Path(__file__).resolve().parents[3]))


def load(name):
    spec = importlib.util.spec_from_file_location(name, SOURCE / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(seed, cohesion, eta, flux, length_scaled, ratio):
    return {"seed": seed, "job_id": f"j_{seed}", "wall_seconds": 1.0, "fit_converged": True,
            "fit_r_squared": 0.97, "saturated_mass_flux": flux,
            "saturation_length": length_scaled * 1e-3, "saturation_length_scaled": length_scaled,
            "impact_threshold": 0.1, "threshold_ratio": {"shao_lu": ratio, "clifton": ratio / 2},
            "fluid_threshold": {"shao_lu": 0.2, "clifton": 0.3},
            "fragmentation_number": eta, "particle_speed": 1.0,
            "travel_over_saturation_length": 10.0, "saturated": True}


def sweep_document():
    """L_s/(s<d>) = 0.01 eta_f^0.5 exactly on the cohesive beds; Q_s twice the loose bed's."""
    beds = [{"cohesion": 0.0, "runs": [run(s, 0.0, None, 1e-3 + s * 1e-5, 0.2, 0.7)
                                       for s in (1, 2)]}]
    for c, eta in ((1e-5, 700.0), (1e-4, 70.0), (1e-3, 7.0)):
        beds.append({"cohesion": c, "runs": [run(s, c, eta, 2 * (1e-3 + s * 1e-5),
                                                 0.01 * math.sqrt(eta), 0.9) for s in (1, 2)]})
    return {"beds": beds}


def test_power_law_and_flux_ratio_come_from_the_runs():
    sweep = load("eta_f_sweep")
    doc = sweep_document()
    sweep.summarize(doc)
    law = doc["saturation_length_power_law"]
    assert law["exponent"] == pytest.approx(0.5, abs=1e-12)
    assert law["prefactor"] == pytest.approx(0.01, rel=1e-12)
    assert law["r_squared"] == pytest.approx(1.0, abs=1e-12)
    cohesive = doc["beds"][1]
    assert cohesive["flux_over_loose"]["mean"] == pytest.approx(2.0, rel=1e-12)
    assert cohesive["saturated_runs"] == 2
    loose = doc["beds"][0]
    assert loose["saturated_mass_flux"]["standard_error"] == pytest.approx(5e-6, rel=1e-9)


def test_figures_are_written_from_the_document(tmp_path):
    sweep = load("eta_f_sweep")
    doc = sweep_document()
    sweep.summarize(doc)
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(doc))
    out = subprocess.run([sys.executable, str(SOURCE / "bench" / "figs45.py"), "--sweep",
                          str(path), "--figures", str(tmp_path)],
                         capture_output=True, text=True, env=dict(os.environ, MPLBACKEND="Agg"))
    assert out.returncode == 0, out.stderr
    for name in ("figs45_fig4", "figs45_fig5", "figs45_flux"):
        svg = (tmp_path / f"{name}.svg").read_text()
        assert svg.startswith("<?xml") and "</svg>" in svg
    # The fitted power law is drawn in Fig. 5b with its exponent.
    assert "exponent 0.50" in (tmp_path / "figs45_fig5.svg").read_text()
