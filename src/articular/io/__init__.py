"""Files in and out: surfaces (STL, PLY, OBJ, VTK, VTP), label maps (NRRD, NIfTI), results."""

from articular.io.surfaces import check_units, read_surface, write_vtp

__all__ = ["check_units", "read_surface", "write_vtp"]
