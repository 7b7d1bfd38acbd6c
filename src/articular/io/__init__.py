"""Files in and out: surfaces (STL, PLY, OBJ, VTK, VTP), label maps (NRRD, NIfTI), results."""

from articular.io.labelmap import LabelMap, read_label_map
from articular.io.surfaces import check_units, read_surface, write_vtp

__all__ = ["LabelMap", "check_units", "read_label_map", "read_surface", "write_vtp"]
