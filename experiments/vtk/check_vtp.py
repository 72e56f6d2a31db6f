#!/usr/bin/env python3
"""Reads spreadsense's .vtp snapshots back with VTK's own XML reader (an independent check of
the files ParaView will open). Needs Debian's python3-vtk9: apt-get install python3-vtk9, and
Debian's interpreter: /usr/bin/python3 experiments/vtk/check_vtp.py OUT/snapshots/*.vtp"""
import sys

from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

bad = 0
for path in sys.argv[1:]:
    r = vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    o = r.GetOutput()
    pd = o.GetPointData()
    names = [pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())]
    ok = (r.GetErrorCode() == 0 and o.GetNumberOfPoints() == o.GetNumberOfVerts()
          and all(n in names for n in ("id", "radius", "velocity", "angular_velocity")))
    t = o.GetFieldData().GetArray("TimeValue").GetValue(0)
    print(f"{path}: {o.GetNumberOfPoints()} points, t = {t * 1e3:.4f} ms, arrays {names}: "
          + ("ok" if ok else "BAD"))
    bad += not ok
sys.exit(1 if bad or not sys.argv[1:] else 0)
