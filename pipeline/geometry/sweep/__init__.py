"""The sweep mesher (TerraForm, B-Mesh): a quad cage of rings swept along the bones.

The skeleton is cut into chains at its branch joints (three or more bones) and its leaves.
Along each chain, rings of `ring_vertices` points circle the interpolated spheres, carried by
rotation-minimising frames (double reflection) so they never twist. A branch joint becomes
the convex hull of points on its sphere: one disc-shaped cap per chain plus filler points
between them. Every point lies on the sphere, so every point is a hull vertex, and because
the caps are kept apart each cap ring is a face of the hull. Dropping the cap faces leaves a
hole bounded by exactly the ring the chain's tube starts from. Tubes run strictly in front of
their cap plane, so they cannot cut back into the hull. Leaves end in hemispherical caps.

The cage is inflated so that its Catmull-Clark limit surface, not the cage itself, follows
the spheres: a regular ring of n points has a limit radius (2 + cos(2 pi / n)) / 3 of the
cage radius.

All arrays are float64 metres; rings are wound so the cage faces outward.

Modules: model (parameters and records), chains, caps, rings (sweeping a chain), hulls,
builder (the growing cage), cage (hull-joined, calibrated) and union (joined by a boolean
union).
"""

from bestiary.geometry.sweep.cage import calibrated_cage, sweep_cage
from bestiary.geometry.sweep.model import SweepError, SweepParams
from bestiary.geometry.sweep.union import flip_needles, sweep_union

__all__ = ["SweepError", "SweepParams", "calibrated_cage", "flip_needles", "sweep_cage",
           "sweep_union"]
