"""Mesh operations on a scene's curves: a facade over the modules that hold them.

lisfem's solver and Surface Evolver's commands share one stack, split by concept:

- :mod:`lisfem.mesh.topology`: chains (maximal paths of edges through plain vertices), special
  vertices, and the carrying of edge and vertex attributes to new edges and vertices;
- :mod:`lisfem.mesh.resampling`: chain rebuilds, the solver's coarse-to-fine levels (:func:`refine` with
  counts, :func:`resample`, :func:`coarsen`, :func:`redistribute`, :func:`with_element`,
  :func:`to_arcs`, :func:`level_counts`, :func:`rebuild`);
- :mod:`lisfem.mesh.operations`: Surface Evolver's index-stable commands (:func:`split_edges` ``r``,
  :func:`refine_long` ``l``, :func:`delete_short` ``t``, :func:`average_vertices` ``V``) and the
  projection of new vertices onto constraints (:func:`newton_onto`, :func:`project`);
- :mod:`lisfem.mesh.tangle`: the tangle check (:func:`crossing_pairs`, :func:`edges_cross`).

The surface model's triangles have their own modules, not re-exported here (their ``refine``
is not the curves'): :mod:`lisfem.mesh.triangles` (``refine``, ``equiangulate``,
``average_vertices``, ``delete_short_edges``, ``remove_thin_facets``, quality measures) and
:mod:`lisfem.mesh.start_shapes`.

This module re-exports their public names only (:data:`__all__`), so ``lisfem.mesh.refine``
works; inside lisfem, and for anything not listed here, import from the module that defines the
name. Setting an attribute here (a monkeypatch) does not reach the module that holds it: patch
that module instead.
"""

from lisfem.mesh.topology import (Chain, arc_polyline, chain_dofs, chain_turning, chains,
                                  special_vertices)
from lisfem.mesh.resampling import (chain_edge_counts, coarsen, level_counts, rebuild,
                                    redistribute, refinable_chains, refine, resample, to_arcs,
                                    with_element)
from lisfem.mesh.operations import (average_vertices, delete_short, newton_onto, project,
                                    refine_long, split_edges)
from lisfem.mesh.tangle import crossing_pairs, edges_cross

__all__ = [
    # topology
    "Chain", "arc_polyline", "chain_dofs", "chain_turning", "chains", "special_vertices",
    # resampling
    "chain_edge_counts", "coarsen", "level_counts", "rebuild", "redistribute",
    "refinable_chains", "refine", "resample", "to_arcs", "with_element",
    # operations (Surface Evolver's commands, projection onto constraints)
    "average_vertices", "delete_short", "newton_onto", "project", "refine_long", "split_edges",
    # tangle
    "crossing_pairs", "edges_cross",
]
