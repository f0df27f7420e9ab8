"""The Python client against a real daemon with real jobs (clients/python/README.md):
submit -> wait -> summary/series, sweeps -> table -> figures, and the daemon's problem+json
errors as SaltusError with the pointer of the field at fault."""
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

import saltus
from saltus import Client, SaltusError
from saltus import figures

# A splash small enough for the default suite: a 10 x 10 x 5 <d> bed, 5 ms after impact.
SMALL_SPLASH = {"scene": "splash", "bed": {"length": 2.0e-3, "width": 2.0e-3, "height": 1.0e-3},
                "numerics": {"duration": 0.005}, "output": {"snapshots": False}}


def parses_as_svg(path):
    root = ET.parse(path).getroot()
    return root.tag.endswith("svg")


def test_submit_wait_summary_and_series(daemon):
    c = Client(daemon)
    job = c.submit({"scene": "collision", "collision": {"speed": 0.5}})
    assert job.state in ("queued", "running")
    job.wait(timeout=60)
    assert job.state == "succeeded", job.log()
    s = job.summary()
    assert abs(s["restitution"] - s["restitution_expected"]) < 0.01
    # A grain falling in still air: its kinetic energy rises toward the terminal speed's.
    fall = c.submit({"scene": "settling", "numerics": {"duration": 0.05}}).wait(timeout=60)
    assert fall.state == "succeeded", fall.log()
    t, ke = fall.series("kinetic_energy", out_dir=os.getcwd())
    assert len(t) == len(ke) > 10
    assert ke[-1] > ke[1] > 0
    assert any(j.id == job.id for j in c.jobs())
    lean = [j for j in c.jobs(view="basic") if j.id == job.id]
    assert len(lean) == 1 and "config" not in lean[0].data
    assert lean[0].refresh()["config"]["scene"] == "collision"


def test_invalid_config_is_an_exception_with_the_pointer(daemon):
    with pytest.raises(SaltusError) as e:
        Client(daemon).submit({"scene": "collision", "material": {"restitution": 2.0}})
    assert e.value.status == 422
    assert e.value.pointer == "/material/restitution"
    assert "/material/restitution" in str(e.value)


def test_bad_sweep_point_is_an_exception_naming_the_point(daemon):
    c = Client(daemon)
    before = len(c.jobs(limit=500))
    with pytest.raises(SaltusError) as e:
        c.sweep(base={"scene": "collision"}, axes={"material.restitution": [0.5, 1.5]})
    assert e.value.status == 422
    assert e.value.pointer == "/axes/material.restitution/1"
    assert e.value.point == 1
    assert len(c.jobs(limit=500)) == before


def test_collision_sweep_table_rows_and_cancel(daemon):
    c = Client(daemon)
    sw = c.sweep(base={"scene": "collision"},
                 axes={"material.restitution": [0.6, 0.8], "collision.speed": [0.5, 1.0]})
    sw.wait(timeout=120)
    assert sw.state == "succeeded"
    rows = sw.table()
    if not isinstance(rows, list):  # pandas
        rows = rows.to_dict("records")
    assert len(rows) == 4
    for r in rows:
        assert abs(r["restitution.mean"] - r["material.restitution"]) < 0.01
        assert r["restitution.count"] == 1
    assert "restitution.mean" in sw.table_csv().splitlines()[0]
    # Cancel of a sweep that has ended changes nothing.
    assert c.cancel(sw.id).state == "succeeded"
    # A running one: every child ends cancelled.
    slow = c.sweep(base={"scene": "settling", "numerics": {"duration": 60.0}},
                   axes={"material.density": [900.0, 2650.0, 3000.0]})
    slow.cancel().wait(timeout=60)
    assert slow.state == "cancelled"
    assert {j.state for j in slow.jobs()} == {"cancelled"}


def test_splash_sweep_figures_are_written_as_svg_and_png(daemon, tmp_path):
    c = Client(daemon)
    sw = c.sweep(base=SMALL_SPLASH, axes={"material.cohesion": [0.0, 1.0e-6]}, seeds=2,
                 name="figure test")
    sw.wait(timeout=300)
    assert sw.state == "succeeded", [j.log() for j in sw.jobs() if j.state != "succeeded"]
    table = sw.table_document()
    assert table["complete"]
    row = table["rows"][1]
    assert row["values"]["splashed_count.mean"]["count"] == 2
    assert row["values"]["fragmentation_number"]["mean"] > 0
    assert "splash_speed_histogram" in row["series"]
    paths = figures.render_all(table, str(tmp_path / "figs"))
    names = sorted(os.path.basename(p) for p in paths)
    assert names == ["fig2.png", "fig2.svg", "fig3.png", "fig3.svg"]
    for p in paths:
        assert os.path.getsize(p) > 1000
        if p.endswith(".svg"):
            assert parses_as_svg(p)
    # Saltation figures draw from any table too, noting what is missing.
    for name, draw in (("fig4", figures.fig4), ("fig5", figures.fig5)):
        svg, _ = figures.save(draw(table), str(tmp_path / "figs"), name)
        assert parses_as_svg(svg)
    # The command line renders the same from the sweep's id.
    out = tmp_path / "cli"
    run = subprocess.run([sys.executable, "-m", "saltus.figures", sw.id, "--out", str(out),
                          "--url", daemon], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert parses_as_svg(out / "fig2.svg") and parses_as_svg(out / "fig3.svg")


@pytest.mark.slow
def test_example_reproduces_fig2_on_a_reduced_grid(daemon, tmp_path):
    example = os.path.join(os.environ["SALTUS_SOURCE_DIR"], "examples", "fig2_reduced_grid.py")
    run = subprocess.run([sys.executable, example, "--url", daemon, "--out", str(tmp_path),
                          "--smallest"], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout + run.stderr
    assert parses_as_svg(tmp_path / "fig2.svg")
    assert (tmp_path / "fig2.png").stat().st_size > 1000


def test_package_version():
    assert saltus.__version__ == "1.0.0"
