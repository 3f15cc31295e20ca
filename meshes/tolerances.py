"""Numerical tolerances shared by the mesh code, in one place (size and memory limits: meshes.limits)."""

#: A triangle whose doubled area (|cross|) is below this, relative to the square of its longest edge, is
#: degenerate (a sliver of aspect ratio 1e6 or worse, collinear, or with a repeated index) and contributes
#: nothing to vertex normals. float32 rounding of the cross product is about 1e-7 of the same scale.
DEGENERATE_AREA_REL = 1e-6

#: A summed vertex normal shorter than this has no direction (positions are conditioned to about unit size).
ZERO_NORMAL = 1e-30

#: A vertex whose summed normal is shorter than this fraction of the sum of its contributions' lengths had
#: its contributions cancel (a vertex between opposite faces); it gets FALLBACK_NORMAL.
CANCELLED_NORMAL_REL = 1e-5

#: The normal given to a vertex with no valid triangle (+Z): defined, unit, and counted in diagnostics.
FALLBACK_NORMAL = (0.0, 0.0, 1.0)

#: Supplied normals are accepted when every one has a length within this of 1.
UNIT_NORMAL_TOL = 1e-3

#: A part with fewer triangles than this at a decimation target is kept as it is.
MIN_PART_TRIANGLES = 8

#: A decimated level whose achieved triangle count is off its request by more than this fraction says why in
#: its note and is labelled by what it achieved (e.g. "3.1%" where "2%" was asked).
LOD_TARGET_REL = 0.05

#: A part whose decimator ended further than this from the part's target, relative to the target ...
PART_STALL_REL = 0.05

#: ... and by more than this many triangles (a part asked for 8 and given 10 has not stalled) has stalled, and
#: is decimated again with the method's fallback (meshes.lod.FALLBACK); the closer result is kept.
PART_STALL_ABS = 8

#: meshoptimizer's target_error is relative to the mesh's extent, range [0, 1]; at 1 no error bound stops it
#: and only the target count (and its topology rules) does, as the ladder asks for counts, not errors.
MESHOPT_TARGET_ERROR = 1.0

#: A part with fewer than MIN_PART_TRIANGLES triangles at min(fraction, this) is kept whole: the parts too
#: small for a 2% level stay whole at every level, so a finer level never carries the error of small parts
#: that a coarser one left alone (docs/MEASUREMENTS.md, WHOLE_PART_FRACTION).
WHOLE_PART_FRACTION = 0.02

#: Framing the body (meshes.model.framing): the per-axis quantiles of the area-weighted surface that bound its
#: bulk, FRAME_QUANTILE and 1 - FRAME_QUANTILE. A part holding less than this share of the area on one side is
#: not the bulk: the builtin car's smallest side parts (mirrors, lights) each hold a few per mille, and the box
#: widened by FRAME_MARGIN below still meets them, so they stay framed; a logo metres away does not.
FRAME_QUANTILE = 0.01

#: The bulk box is widened on every side by this fraction of its diagonal before parts are tested against it.
FRAME_MARGIN = 0.1

#: Per-corner normals (one per index) that agree within this (the largest component difference) share a vertex
#: when the loader splits vertices where corners disagree.
CORNER_NORMAL_TOL = 1e-6

#: A level above 1 between powers of 4 (x2.7) is the next power's midpoint subdivision decimated by meshoptimizer's
#: simplifyWithAttributes, the original's vertices locked and the vertex normals weighted by this against the
#: geometric error (relative to the mesh's extent), so that it keeps the midpoints where the normal varies most
#: (meshes.lod.decimate_keeping_normals); chosen by tests/test_meshes_lod.py's per_vertex_error
#: (docs/MEASUREMENTS.md, NORMAL_ATTRIBUTE_WEIGHT).
NORMAL_ATTRIBUTE_WEIGHT = 20.0
