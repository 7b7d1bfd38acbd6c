"""Elastic-foundation contact: pressure laws, ray casting, metrics, force-controlled solves."""

from articular.contact.ef import ContactState, ElasticFoundation, FaceResults, Layer
from articular.contact.equilibrium import EquilibriumResult, HeldLoadWarning, solve_equilibrium, solve_motion
from articular.contact.laws import CrushedLayerWarning, aggregate_modulus
from articular.contact.metrics import ContactMetrics, plane_regions, regional_metrics, surface_metrics

__all__ = [
    "ContactMetrics",
    "ContactState",
    "CrushedLayerWarning",
    "ElasticFoundation",
    "EquilibriumResult",
    "FaceResults",
    "HeldLoadWarning",
    "Layer",
    "aggregate_modulus",
    "plane_regions",
    "regional_metrics",
    "solve_equilibrium",
    "solve_motion",
    "surface_metrics",
]
