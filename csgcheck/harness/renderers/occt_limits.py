"""OpenCASCADE's documented behaviour where it may differ from the thesis's exact reading,
for its adapter (``occt.py``) and the judge. Sources: OpenCASCADE 8.0.1 (tag of the
``cadquery-ocp-novtk 8.0.1.1.0`` wheel, github.com/Open-Cascade-SAS/OCCT at b8f597c677).

- **Boolean failure.** ``BOPAlgo_BOP`` reports a failed operation as error alerts
  (``BOPAlgo_Alert*``, BOPAlgo_Options.hxx:26-29: "Error means that the algorithm has
  failed"); the builder (``translators/brep.py``) raises ``BrepError`` naming the CSG line
  and the alerts, and also when the result is null or ``BRepCheck_Analyzer`` finds it
  invalid. The renderer then fails (exit 3), never draws a picture.
- **Fuzzy tolerance.** Faces, edges and vertices closer than the fuzzy value are one
  (BOPAlgo_Options.hxx:31: "additional tolerance for the operation to detect touching or
  coinciding cases"), and OpenCASCADE raises any smaller value to ``Precision::Confusion()``
  = 1e-7 (BOPAlgo_Options.cxx:105-107), an absolute length "tuned essentially with
  mechanical design applications, on the basis of the millimeter" (Precision.hxx:125-165).
  So the builder works in a frame where the scene, its eye and lamps are 100 units across
  (``brep.Frame``): there 1e-7 is 1e-9 of the scene, the reference's own fp64 CSG tolerance
  (``brep.fuzzy_value``), whatever the scene's scale or offset. Measured without the frame:
  the ground clipped to a box 3e9 across failed (``BOPAlgo_AlertBuilderFailed``), 3e10 across
  came back with twice its volume and no error (goruntu1 x1e4 drew the ground everywhere).
  Coincident faces closer than 1e-9 of the scene are one face to OpenCASCADE as to the
  reference; an edge or face smaller than that cannot be built.
- **Boolean robustness.** Measured on 36 trees of a sphere, a sheared box, a tilted cylinder
  and cone, a PLANE and the ground (tests/test_occt.py's shapes, four cone positions, every
  operator in every place), built in the frame: 2 came out invalid (``BRepCheck_Analyzer``,
  warning ``BOPAlgo_AlertFaceBuilderUnusedEdges``), both the PLANE united with
  ``(sphere + box) - (cylinder + cone)``; built in scene units (no frame) 4 did, with
  ``BOPAlgo_AlertTooSmallEdge`` and ``BOPAlgo_AlertAcquiredSelfIntersection``. The renderer
  fails there (exit 3, the CSG line and the alerts), as it must, rather than draw an
  invalid solid; the judge has nothing to predict.
- **Cost per primitive.** Building: one ``BOPAlgo_BOP`` per CSG line (a chain of differences
  or nested unions as one, ``brep.Group``), each on the shape built so far, then checked by
  ``BRepCheck_Analyzer`` (half of the Boolean's own time): measured 0.04-0.09 s for the
  bundled scenes, 1.1 s for flake_chain (a slab minus 600 spheres, one Boolean), 16 s for
  tests/occt_scenes/deep_mixed_1e4.rt (120 Booleans of changing operators on a shape of up
  to 427 faces, about 0.13 s each). Casting: ``IntCurvesFace_ShapeIntersector::
  PerformNearest`` tries every face of the shape for every ray (IntCurvesFace_Shape
  Intersector.cxx:58-110, no hierarchy); the adapter tries only the faces whose box the ray
  meets (``occt.Caster``), nearest first. Measured on primary rays at 96x60 (5760 rays, one
  core, same distances all three): goruntu1 0.15 s shape intersector, 0.12 s culled,
  0.44 s ``BRepIntCurveSurface_Inter`` (it lists every intersection); flake_chain (612
  faces) 4.9 s, 2.5 s, 52 s. A face with many holes costs more per ray (its 2-D
  classification runs over every wire: 0.3 ms a ray on flake_chain's slab). Whole renders
  at 96x60 with shadows: 0.2-0.5 s for the bundled scenes, 2 s for flake_flat's 821
  spheres, 4.4 s for flake_chain.
- **Half-spaces clipped.** A GROUND or PLANE is a half-space in common with one box about
  the finite primitives, the eye and the lamps, grown by ``brep.CLIP_MARGIN`` = 1000 scene
  sizes: beyond it the stand-in ends. The adapter hands the box to the judge as each
  half-space's slab (``RenderOutput.slabs``), whose ``regions.slab_band`` marks the pixels
  whose ray passes through what the box leaves out (a ground seen to 1000 sizes ends 0.1
  pixel under the horizon at 96x60 for an eye one size above it). The box's faces are no
  surface of the scene: a ray (primary or reflected) that reaches one, from inside a
  half-space, is a miss, as the reference's span that ends at infinity (halfspace.cl); a
  plane such a ray would cross beyond the box, over 1000 sizes away, is not seen: for a
  primary ray the slab band marks it, for a reflected one nothing does yet.
- **Precision.** Planes and quadrics (every primitive's surface) are intersected
  analytically in float64 (IntCurvesFace_Intersector.cxx:142-146; others by a polyhedral
  approximation): a surface is placed to a few ulps of its coordinates. A hit within a
  face's edge tolerance of its boundary counts as on it (IntCurvesFace_Intersector.cxx:
  235-290: the 2-D classification tolerance is the larger of :data:`CLASSIFY_TOLERANCE` and
  the edges' own, ``Precision::Confusion()`` or the Boolean's fuzzy value), so a silhouette
  may move by that: 1e-9 of the scene in the frame.
"""

from __future__ import annotations

from csgcheck.scenes import Scene
from csgcheck.scenes.geometry import scene_extent

#: Relative precision of a surface's position: float64 analytic intersection in the frame,
#: a few ulps of the coordinates (as POV-Ray's, povray_limits.RELATIVE_PRECISION); a hit
#: within a face's edge tolerance (1e-9 of the scene in the frame) of its boundary counts as
#: on the face, which moves a silhouette by at most that.
RELATIVE_PRECISION = 2.0**-50
#: The 2-D classification tolerance given to ``IntCurvesFace_ShapeIntersector::Load``
#: (the edges' own tolerance is used where larger: IntCurvesFace_Intersector.cxx:235-248).
CLASSIFY_TOLERANCE = 1e-9
#: ``Precision::Confusion()`` (Precision.hxx:165).
CONFUSION = 1e-7
#: Secondary rays (shadow feelers, reflections) ignore OpenCASCADE's hits nearer than this
#: share of the scene's size to their origin: OpenCASCADE puts a point on a curved face to
#: within its tolerance, not to the ulps the reference's offset (shade.cl offset_origin)
#: covers, and a feeler starting a hair inside its own surface must not shadow it.
SELF_HIT_RELATIVE = 1e-9

#: None of OpenCASCADE's behaviours needs a prediction on the bundled scenes (compare
#: exits 0 on each); the clipping box's band is the judge's slab band (``RenderOutput.slabs``).
PREDICTORS: tuple = ()


def self_hit_distance(scene: Scene) -> float:
    """The distance along a secondary ray within which a hit is its origin's own surface:
    :data:`SELF_HIT_RELATIVE` of the scene's size (in the frame, ``Precision::Confusion()``:
    the faces' own tolerance)."""
    return SELF_HIT_RELATIVE * scene_extent(scene)[0]
