"""Write volume meshes with nodal fields for ParaView (VTK XML unstructured grid, ``.vtu``).

VTK is used directly: meshio 5 knows VTK's quadratic wedge in its VTU tables but not in its
``Mesh`` class, so it cannot write the C3D15 layers the 3-D FE tier uses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from articular.errors import InputError

__all__ = ["write_vtu", "VTK_CELL_TYPES"]

#: CalculiX element type → (VTK cell type, nodes). CalculiX's node order is VTK's for all of them.
VTK_CELL_TYPES = {"C3D4": (10, 4), "C3D10": (24, 10), "C3D8": (12, 8), "C3D8I": (12, 8), "C3D8R": (12, 8),
                  "C3D20": (25, 20), "C3D20R": (25, 20), "C3D6": (13, 6), "C3D15": (26, 15)}


def write_vtu(path: str | Path, coordinates_mm: np.ndarray, elements: np.ndarray, element_type: str,
              point_data: dict[str, np.ndarray]) -> Path:
    """Write one element type's mesh with per-node fields (put the unit in each name, ``stress_MPa``)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkUnstructuredGrid
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter

    if element_type not in VTK_CELL_TYPES:
        raise InputError(f"write_vtu: element type {element_type!r} has no VTK cell here; known: "
                         f"{', '.join(VTK_CELL_TYPES)}")
    vtk_type, k = VTK_CELL_TYPES[element_type]
    el = np.ascontiguousarray(elements, dtype=np.int64)
    x = np.ascontiguousarray(coordinates_mm, dtype=float)
    if el.ndim != 2 or el.shape[1] != k:
        raise InputError(f"write_vtu: {element_type} has {k} nodes per element, got shape {el.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    grid = vtkUnstructuredGrid()
    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(x, deep=True))
    grid.SetPoints(pts)
    cells = vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.arange(0, k * len(el) + 1, k, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(el.ravel(), deep=True))
    grid.SetCells(vtk_type, cells)
    for name, values in point_data.items():
        arr = np.ascontiguousarray(np.asarray(values, dtype=float))
        if arr.shape[0] != len(x):
            raise InputError(f"write_vtu: field {name!r} has {arr.shape[0]} values for {len(x)} nodes")
        v = numpy_to_vtk(arr, deep=True)
        v.SetName(name)
        grid.GetPointData().AddArray(v)
    writer = vtkXMLUnstructuredGridWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(grid)
    writer.SetDataModeToBinary()
    if writer.Write() != 1:
        raise OSError(f"{path}: VTK could not write the file")
    return path
