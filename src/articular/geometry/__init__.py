"""Geometry: triangle surfaces, rigid transforms, label maps → surfaces, cartilage layers."""

from articular.geometry.cartilage import split_layers, thickness_from_surface, transplant_cartilage, uniform_cartilage
from articular.geometry.segmentation import label_surface
from articular.geometry.surface import Surface
from articular.geometry.transforms import rotation_matrix, transform_points, translation

__all__ = [
    "Surface",
    "label_surface",
    "rotation_matrix",
    "split_layers",
    "thickness_from_surface",
    "transform_points",
    "translation",
    "transplant_cartilage",
    "uniform_cartilage",
]
