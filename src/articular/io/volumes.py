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
    from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter

    from articular.io.surfaces import add_vtk_fields, vtk_cells, vtk_points, write_vtk_xml

    if element_type not in VTK_CELL_TYPES:
        raise InputError(f"write_vtu: element type {element_type!r} has no VTK cell here; known: "
                         f"{', '.join(VTK_CELL_TYPES)}")
    vtk_type, k = VTK_CELL_TYPES[element_type]
    el = np.asarray(elements)
    if el.ndim != 2 or el.shape[1] != k:
        raise InputError(f"write_vtu: {element_type} has {k} nodes per element, got shape {el.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    grid = vtkUnstructuredGrid()
    grid.SetPoints(vtk_points(coordinates_mm))
    grid.SetCells(vtk_type, vtk_cells(el))
    add_vtk_fields(grid.GetPointData(), point_data, len(coordinates_mm), "nodes", "write_vtu")
    return write_vtk_xml(vtkXMLUnstructuredGridWriter(), grid, path)
