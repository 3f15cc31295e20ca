"""Numerical tolerances and size limits shared by the mesh code, in one place."""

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

#: Largest uncompressed size a single zip entry may inflate to (bytes); larger is refused as a zip bomb.
MAX_ZIP_ENTRY_BYTES = 512 * 1024 * 1024

#: Largest total uncompressed size of an archive (bytes).
MAX_ZIP_TOTAL_BYTES = 2 * 1024 * 1024 * 1024

#: Largest compression ratio of one entry; real JSON compresses ~4-10x, a bomb by 1000x and more.
MAX_ZIP_RATIO = 200.0

#: A part with fewer triangles than this at a decimation target is kept as it is.
MIN_PART_TRIANGLES = 8
