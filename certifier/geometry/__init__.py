"""Geometry core: shapes, facets, free space, poses and C-obstacles."""

from certifier.geometry.facets import ContactRelations, Facet, contact_relations, facets
from certifier.geometry.freespace import (
    Region,
    box_from_half_width,
    facet_interval,
    facet_regions,
    free_space_regions,
    region_facets,
)
from certifier.geometry.immobilize import (
    ImmobilizationTable,
    form_closure_witness,
    immobilization_table,
    is_form_closure,
    positively_spans_plane,
)
from certifier.geometry.library import DEFAULT_SHAPE, get_shape, random_polygon, shape_names
from certifier.geometry.primitives import edge_normals, rotate, rotation, wrap_angle
from certifier.geometry.shape import GEOM_TOL, Shape, shape_digest

__all__ = ["DEFAULT_SHAPE", "GEOM_TOL", "ContactRelations", "Facet", "ImmobilizationTable", "Region",
           "Shape", "box_from_half_width", "contact_relations", "facet_interval", "facet_regions", "facets",
           "form_closure_witness", "free_space_regions", "get_shape", "immobilization_table",
           "is_form_closure", "positively_spans_plane", "random_polygon", "region_facets", "rotation",
           "shape_digest", "shape_names", "edge_normals", "rotate", "wrap_angle"]
