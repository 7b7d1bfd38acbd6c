"""Geometry: triangle surfaces, rigid transforms, label maps → surfaces, cartilage layers."""

from articular.geometry.surface import Surface
from articular.geometry.transforms import rotation_matrix, transform_points, translation

__all__ = ["Surface", "rotation_matrix", "transform_points", "translation"]
