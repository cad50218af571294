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

This module only re-exports their names (public and the private ones other modules and tests
use), so ``lisfem.mesh.refine`` and ``from lisfem.mesh import chains`` keep working. Setting an
attribute here (e.g. a monkeypatch of ``_ALL_PAIRS_LIMIT``) does not reach the module that
holds it: patch that module instead.
"""

from lisfem.model.local_circles import (arc_lengths as _arc_lengths, arc_point as _arc_point,
                                        edge_curvatures as _edge_curvatures, menger as _menger,
                                        redistribute_points)  # noqa: F401
from lisfem.mesh.topology import (Chain, _attribute_codes, _chain_points, _CHAIN_CACHE,
                                  _CHAIN_CACHE_SIZE, _edge_fields, _incident_pairs, _membership,
                                  _remember, _topology_key, _vertex_attributes, _walk_chains,
                                  arc_polyline, chain_dofs, chain_turning, chains,
                                  special_vertices)  # noqa: F401
from lisfem.mesh.resampling import (_chain_walls, chain_edge_counts, coarsen, level_counts,
                                    rebuild, redistribute, refinable_chains, refine, resample,
                                    to_arcs, with_element)  # noqa: F401
from lisfem.mesh.operations import (_across, _compact, _lengths, _local_curvatures,
                                    _value_and_grad, average_vertices, delete_short, newton_onto,
                                    project, refine_long, split_edges)  # noqa: F401
from lisfem.mesh.tangle import (_ALL_PAIRS_LIMIT, _all_pairs, _candidate_pairs, _orient,
                                _segments_intersect, crossing_pairs, edges_cross)  # noqa: F401
