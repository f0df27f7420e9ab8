"""Checks a Saltus result file against the contract layout (docs/api.md "HDF5 result file",
H5MD 1.1) with h5py, and every value against an expected document written by the C++ test.

usage: check_result_layout.py RESULT.h5 EXPECTED.json RESULT.xmf
Exit status 0 and "layout OK" on success; 1 and the list of problems otherwise.
Run with the system interpreter (/usr/bin/python3, python3-h5py), not a pyenv one.
"""
import json
import os
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np

problems = []


def check(condition, message):
    if not condition:
        problems.append(message)
    return condition


def text(value):
    return value.decode() if isinstance(value, bytes) else str(value)


def is_extendible_series(ds):
    return (ds.maxshape[0] is None and ds.chunks is not None and ds.shuffle
            and ds.compression == "gzip")


def check_element(f, path, expected_value, dtype_kind="f", rows=None):
    """A time-dependent H5MD element: step, time, value with matching lengths and values."""
    if not check(path in f and isinstance(f[path], h5py.Group), f"{path}: missing group"):
        return
    g = f[path]
    for name in ("step", "time", "value"):
        if not check(name in g, f"{path}/{name}: missing"):
            return
    step, time, value = g["step"], g["time"], g["value"]
    check(step.dtype.kind == "i" and step.ndim == 1, f"{path}/step: not an integer [T]")
    check(time.dtype.kind == "f" and time.ndim == 1, f"{path}/time: not a float [T]")
    check(value.dtype.kind == dtype_kind, f"{path}/value: dtype {value.dtype}")
    check(step.shape[0] == time.shape[0] == value.shape[0],
          f"{path}: lengths step {step.shape} time {time.shape} value {value.shape}")
    for ds in (step, time, value):
        check(is_extendible_series(ds), f"{ds.name}: not chunked+shuffle+gzip extendible")
    if rows is not None:
        check(value.shape[1:] == rows, f"{path}/value: shape {value.shape}, rows {rows}")
    if expected_value is not None:
        check(list(step[:]) == expected_value["step"], f"{path}/step values differ")
        check(list(time[:]) == expected_value["time"], f"{path}/time values differ")
        check(np.array_equal(value[:], np.array(expected_value["value"])), f"{path}/value values differ")


def main():
    h5_path, expected_path, xmf_path = sys.argv[1:4]
    e = json.load(open(expected_path))
    N, T = e["particles"], e["frames"]
    with h5py.File(h5_path, "r") as f:
        # /h5md metadata
        h = f["h5md"]
        check(list(h.attrs["version"]) == [1, 1], "h5md version is not {1,1}")
        check("name" in f["h5md/author"].attrs, "h5md/author has no name")
        check(text(f["h5md/creator"].attrs["name"]) == "saltus", "creator name is not saltus")
        check(text(f["h5md/creator"].attrs["version"]) == e["saltus_version"], "creator version")
        check(isinstance(f["h5md/creator"].attrs["name"], bytes), "creator name is not a fixed-length string")
        u = f["h5md/modules/units"].attrs
        check(list(u["version"]) == [1, 0] and text(u["system"]) == "SI", "units module")

        p = f["parameters"].attrs
        check(json.loads(p["config_json"]) == e["config"], "parameters/config_json differs")
        check(text(p["saltus_version"]) == e["saltus_version"], "parameters/saltus_version")

        g = f["particles/grains"]
        box = g["box"]
        check(int(box.attrs["dimension"]) == 3, "box dimension")
        check([text(b) for b in box.attrs["boundary"]] == ["periodic", "periodic", "none"], "box boundary")
        check(list(box["edges"][:]) == e["box"], "box edges")
        check(text(box["edges"].attrs["unit"]) == "m", "box edges unit")
        check(g["diameter"].shape == (N,) and list(g["diameter"][:]) == e["diameter"], "diameter")
        check(g["mass"].shape == (N,) and list(g["mass"][:]) == e["mass"], "mass")

        for name in ("position", "velocity", "angular_velocity"):
            check_element(f, f"particles/grains/{name}",
                          {"step": e["step"], "time": e["time"], "value": e[name]}, rows=(N, 3))
            check(g[name]["value"].dtype == np.float64, f"{name}: not f8")
        check_element(f, "particles/grains/bonds_intact",
                      {"step": e["step"], "time": e["time"], "value": e["bonds_intact"]}, "i", rows=(N,))
        # step/time are one dataset each, hard-linked into every particle element
        for shared in ("step", "time"):
            addresses = {h5py.h5o.get_info(g[n][shared].id).addr
                         for n in ("position", "velocity", "angular_velocity", "bonds_intact")}
            check(len(addresses) == 1, f"{shared} is not shared by hard links")
            check(h5py.h5o.get_info(g["position"][shared].id).rc == 4, f"{shared} link count")
        check(text(g["position/value"].attrs["unit"]) == "m", "position unit")
        check(text(g["position/time"].attrs["unit"]) == "s", "time unit")
        # H5MD readers (h5py, MDAnalysis) need unit strings that Python sees as str: variable
        # length, UTF-8; fixed-length ones come back as bytes.
        for ds in (g["position/value"], g["position/time"], g["velocity/value"],
                   g["angular_velocity/value"], g["diameter"], g["mass"], box["edges"],
                   f["observables/kinetic_energy/value"]):
            unit = ds.attrs.get("unit")
            check(isinstance(unit, str), f"{ds.name}: unit {unit!r} is not a variable-length string")
            tid = ds.attrs.get_id("unit").get_type()
            check(tid.is_variable_str() and tid.get_cset() == h5py.h5t.CSET_UTF8,
                  f"{ds.name}: unit is not variable-length UTF-8")
        check(text(f["observables/kinetic_energy/value"].attrs["unit"]) == "J", "kinetic energy unit")
        check(g["flags"].dtype == np.uint8 and "description" in g["flags"].attrs
              and "1 fixed" in text(g["flags"].attrs["description"]), "flags description")

        obs = f["observables"]
        # bond_breaks is a table of rows, not an H5MD element (docs/results.md)
        names = sorted(n for n in obs if isinstance(obs[n], h5py.Group) and n != "bond_breaks")
        check(names == sorted(e["observables"]), f"observables {names}")
        for name in ("kinetic_energy", "airborne_count", "bonds_broken_tension", "bonds_broken_shear"):
            check(name in obs, f"contract observable {name} missing")
        for name, series in e["observables"].items():
            rows = (len(e["wind_z"]),) if name == "wind_profile" else ()
            check_element(f, f"observables/{name}", series, rows=rows)
        check(list(obs["wind_z"][:]) == e["wind_z"], "observables/wind_z")

        s = f["splash"]
        for name, values in e["splash"].items():
            if name == "rebound":
                continue
            check(name in s and list(s[name][:]) == values, f"splash/{name}")
        for name, values in e["splash"]["rebound"].items():
            check(name in s["rebound"] and list(s["rebound"][name][:]) == values, f"splash/rebound/{name}")

        if "bond_breaks" in e:
            b = obs["bond_breaks"]
            for name, values in e["bond_breaks"].items():
                check(name in b and b[name][:].tolist() == values, f"observables/bond_breaks/{name}")
            check(b["grains"].dtype == np.int32 and b["mode"].dtype == np.uint8
                  and b["position"].shape[1:] == (3,), "bond_breaks types")
            check(text(b["position"].attrs["unit"]) == "m" and text(b["time"].attrs["unit"]) == "s",
                  "bond_breaks units")

        check(json.loads(f["summary"].attrs["json"]) == e["summary"], "summary json")

        # The XDMF sidecar: every HDF DataItem names an existing dataset with its dimensions,
        # and every HyperSlab stays inside it.
        times = list(g["position/time"][:])
        root = ET.parse(xmf_path).getroot()
        grids = root.findall("./Domain/Grid/Grid")
        check(len(grids) == T, f"xmf has {len(grids)} grids, expected {T}")
        for k, grid in enumerate(grids):
            check(float(grid.find("Time").get("Value")) == times[k], f"xmf grid {k} time")
            check(grid.find("Topology").get("NumberOfElements") == str(N), f"xmf grid {k} topology")
        folder = os.path.dirname(os.path.abspath(xmf_path))
        check(not any(i.get("ItemType") == "HyperSlab" for i in root.iter("DataItem")),
              "xmf uses HyperSlab, which ParaView's default reader (Xdmf3ReaderS) cannot read")
        for item in root.iter("DataItem"):
            if item.get("Format") != "HDF":
                continue
            reference, _, selection = item.text.strip().partition("|")
            file_name, dataset = reference.split(":", 1)
            check(not os.path.isabs(file_name), "xmf path is not relative")
            check(os.path.exists(os.path.join(folder, file_name)), f"xmf file {file_name} missing")
            if not check(dataset in f, f"xmf dataset {dataset} missing"):
                continue
            dims = tuple(int(d) for d in item.get("Dimensions").split())
            if not selection:
                check(dims == f[dataset].shape, f"xmf {dataset} dims {dims} vs {f[dataset].shape}")
                continue
            # Xdmf 3 selection: start:stride:count:dataspace, inside the dataset.
            start, stride, count, space = ([int(v) for v in part.split()] for part in selection.split(":"))
            check(tuple(space) == f[dataset].shape, f"xmf {dataset} dataspace {space} vs {f[dataset].shape}")
            check(tuple(count) == dims, f"xmf {dataset} count {count} vs Dimensions {dims}")
            check(all(s + (c - 1) * st < d for s, st, c, d in zip(start, stride, count, space)),
                  f"xmf selection {selection} outside {space}")
    if problems:
        print("layout problems:\n  " + "\n  ".join(problems))
        return 1
    print("layout OK")
    return 0


if __name__ == "__main__":
    sys.exit(main())
