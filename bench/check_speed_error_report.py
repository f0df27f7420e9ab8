#!/usr/bin/env python3
"""Runs speed_error_report --quick into a scratch folder and checks its three files.

usage: check_speed_error_report.py SPEED_ERROR_REPORT OUT_DIR
The JSON must hold a row per shortcut setting with the fields the table of docs/performance.md shows, every
faithful row must have run, the Markdown must be a table with one line per row, and the SVG
must parse as XML with one marker per non-faithful row that has a speed-up and an error.
"""
import json
import math
import pathlib
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET


def fail(message):
    print("FAIL:", message)
    sys.exit(1)


def main():
    binary, out = sys.argv[1], pathlib.Path(sys.argv[2])
    shutil.rmtree(out, ignore_errors=True)
    # Two shortcuts whose settings run, and the multirate key, which is skipped if unknown.
    # Rows measured elsewhere (--saturated), as bench/splash_function_vs_dem.py writes them.
    out.mkdir(parents=True)
    saturated = {"source": "a synthetic measurement", "scene": "saltation, saturated",
                 "reference": {"setting": "dem", "wall_seconds": 1000.0,
                               "metrics": [{"name": "saturated_mass_flux", "value": 2.0e-3,
                                            "stderr": 1e-5},
                                           {"name": "saturation_length", "value": 0.03,
                                            "stderr": 1e-3}]},
                 "rows": [{"setting": "splash_function", "wall_seconds": 0.5,
                           "metrics": [{"name": "saturated_mass_flux", "value": 2.1e-3,
                                        "stderr": 1e-5},
                                       {"name": "saturation_length", "value": 0.036,
                                        "stderr": 1e-3}]}]}
    (out / "saturated.json").write_text(json.dumps(saturated))
    subprocess.run([binary, "--quick", "--out", str(out), "--threads", "1",
                    "--cases", "contact_steps,active_set,multirate",
                    "--saturated", str(out / "saturated.json")], check=True)
    report = json.loads((out / "speed_error.json").read_text())
    rows = report["rows"]
    if report["mode"] != "quick" or not rows:
        fail("no rows in quick mode")
    keys = {"shortcut", "key", "setting", "scene", "faithful", "status", "wall_seconds",
            "speedup", "metrics", "within_10_percent", "verdict"}
    for row in rows:
        if not keys <= row.keys():
            fail(f"row lacks {keys - row.keys()}")
        if row["status"] not in ("ok", "forced", "skipped", "failed", "measured"):
            fail(f"bad status {row['status']}")
        if row["status"] == "skipped" and not row["reason"]:
            fail("a skipped row must say why")
        if row["verdict"] not in ("reference", "within", "outside", "undetermined"):
            fail(f"bad verdict {row['verdict']}")
        if (row["verdict"] == "reference") != row["faithful"]:
            fail("the faithful rows, and only they, are the reference")
        if row["within_10_percent"] != (row["verdict"] == "within"):
            fail("within_10_percent must say verdict == within")
    for shortcut in ("contact_steps", "active_set"):
        for scene in ("splash", "saltation"):
            group = [r for r in rows if r["shortcut"] == shortcut and r["scene"] == scene]
            if not group or not group[0]["faithful"]:
                fail(f"{shortcut}/{scene}: no faithful row first")
            for r in group:
                if r["status"] != "ok":
                    fail(f"{shortcut}={r['setting']}/{scene}: {r['status']} {r['reason']}")
                if not (r["wall_seconds"] > 0 and math.isfinite(r["speedup"])):
                    fail(f"{shortcut}={r['setting']}/{scene}: no wall time or speed-up")
                if len(r["metrics"]) != 3:
                    fail(f"{shortcut}/{scene}: expected 3 metrics")
            if abs(group[0]["speedup"] - 1.0) > 1e-12:
                fail("the faithful row's speed-up must be 1")
            if any(abs(m["relative_error"]) > 0 for m in group[0]["metrics"]
                   if m["relative_error"] is not None):
                fail("the faithful row's error must be 0")
    measured = [r for r in rows if r["status"] == "measured"]
    if [r["faithful"] for r in measured] != [True, False]:
        fail("the --saturated rows: its reference, then its row")
    sf = measured[1]
    if not (abs(sf["speedup"] - 2000.0) < 1e-9 and
            abs(sf["metrics"][0]["relative_error"] - 0.05) < 1e-9 and
            abs(sf["metrics"][1]["relative_error"] - 0.2) < 1e-9 and
            sf["within_10_percent"] is False and sf["verdict"] == "outside" and
            sf["reason"] == "a synthetic measurement"):
        fail(f"the measured row's speed-up and errors: {sf}")
    if "a synthetic measurement" not in (out / "speed_error.md").read_text():
        fail("the Markdown does not name the measured rows' source")
    if not [r for r in rows if r["shortcut"] == "multirate"]:
        fail("multirate rows missing (run or skipped)")
    md = (out / "speed_error.md").read_text().splitlines()
    table = [line for line in md if line.startswith("| ")]
    if len(table) != len(rows) + 1:
        fail(f"markdown has {len(table) - 1} rows for {len(rows)}")
    svg = ET.parse(out / "speed_error.svg").getroot()
    markers = [e for e in svg.iter() if e.tag.endswith("circle") or
               (e.tag.endswith("rect") and e.find("{http://www.w3.org/2000/svg}title") is not None)]
    expected = [r for r in rows if not r["faithful"] and r["speedup"] is not None and
                any(m["relative_error"] is not None for m in r["metrics"])]
    if len(markers) != len(expected):
        fail(f"svg has {len(markers)} markers for {len(expected)} rows")
    # --from re-derives the same verdicts from the file alone.
    again = out / "from"
    subprocess.run([binary, "--from", str(out / "speed_error.json"), "--out", str(again)], check=True)
    derived = json.loads((again / "speed_error.json").read_text())["rows"]
    if [r["verdict"] for r in derived] != [r["verdict"] for r in rows]:
        fail("--from gives other verdicts than the run")
    print(f"ok: {len(rows)} rows, {len(markers)} markers")


if __name__ == "__main__":
    main()
