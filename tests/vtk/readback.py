#!/usr/bin/env python3
"""Read a cfddem run's ParaView files with the VTK library and print what
they hold as JSON: for each .pvd collection the entries, and for each file
its cell or point count, array names, components and a few values."""
import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import vtk
from vtk.util.numpy_support import vtk_to_numpy


def arrays(data):
    out = {}
    for k in range(data.GetNumberOfArrays()):
        a = data.GetArray(k)
        v = vtk_to_numpy(a)
        out[a.GetName()] = {
            "components": a.GetNumberOfComponents(),
            "tuples": a.GetNumberOfTuples(),
            "sum": float(v.sum()) if v.size and v.dtype.kind == "f" and not (v != v).any() else None,
            "first": [x if x == x else None for x in v.reshape(-1)[:3].tolist()],
        }
    return out


def read_vti(p):
    r = vtk.vtkXMLImageDataReader()
    r.SetFileName(str(p))
    r.Update()
    img = r.GetOutput()
    return {"cells": img.GetNumberOfCells(), "dims": list(img.GetDimensions()), "cell_arrays": arrays(img.GetCellData())}


def read_vtp(p):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(str(p))
    r.Update()
    pd = r.GetOutput()
    pts = vtk_to_numpy(pd.GetPoints().GetData()) if pd.GetNumberOfPoints() else []
    return {
        "points": pd.GetNumberOfPoints(),
        "point_arrays": arrays(pd.GetPointData()),
        "points_sum": float(pts.sum()) if len(pts) else 0.0,
    }


def main(run):
    run = Path(run)
    out = {"collections": {}, "files": {}}
    for pvd in sorted((run / "vtk").glob("*.pvd")):
        entries = [(float(e.get("timestep")), e.get("file")) for e in ET.parse(pvd).getroot().iter("DataSet")]
        out["collections"][pvd.name] = entries
        for _, f in entries:
            p = run / "vtk" / f
            out["files"][f] = read_vti(p) if f.endswith(".vti") else read_vtp(p)
    for f in ["averages.vti", "kmt_map.vti"]:
        p = run / "riser" / f
        if p.exists():
            out["files"]["riser/" + f] = read_vti(p)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
