"""Every threshold of the judge, with its source (issue 22).

A number the judge compares with is one of four things, and says which:

- ``TOOL``: a documented value of a tool (its source file and line, or its specification);
- ``THESIS``: the thesis's own value (``../shared/docs/thesis.md``);
- ``FORMULA``: computed from other values by a stated formula;
- ``MEASURED``: chosen by a measurement a script in ``benchmarks/`` reproduces (the script
  named, which names the constant).

``tests/test_thresholds.py`` reads the judge's modules (:data:`MODULES`) and fails on a
module-level numeric constant missing from :data:`TABLE`, or listed with another value.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Basis(StrEnum):
    """Where a threshold comes from."""

    TOOL = "tool"
    THESIS = "thesis"
    FORMULA = "formula"
    MEASURED = "measured"


@dataclass(frozen=True)
class Threshold:
    """One constant of the judge and its source."""

    module: str
    name: str
    value: object
    basis: Basis
    source: str
    #: for a MEASURED one: the benchmarks/ script that reproduces the measurement
    script: str = ""


#: The modules whose constants are the judge's thresholds.
MODULES = (
    "csgcheck.harness.judge.compare",
    "csgcheck.harness.judge.flags",
    "csgcheck.harness.judge.regions",
    "csgcheck.harness.judge.diagnose",
    "csgcheck.harness.judge.silhouette",
    "csgcheck.harness.judge.plausibility",
    "csgcheck.harness.judge.allowance",
    "csgcheck.harness.judge.witness",
    "csgcheck.harness.judge.cross",
    "csgcheck.harness.judge.limits",
    "csgcheck.harness.renderers.predictor",
    "csgcheck.harness.renderers.povray_limits",
    "csgcheck.harness.renderers.openscad_limits",
    "csgcheck.harness.renderers.mesh",
)

RATES = "benchmarks/judge_rates.py"
MEMORY = "benchmarks/memory.py"

_T = Threshold
TABLE: tuple[Threshold, ...] = (
    # --- flags.py: what counts as a disagreement
    _T(
        "csgcheck.harness.judge.flags",
        "SHADING_THRESHOLD",
        2 / 255,
        Basis.MEASURED,
        "two 8-bit steps of a linear channel; false alarms and detection at half and twice it",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.regions",
        "MIN_AREA",
        3,
        Basis.MEASURED,
        "regions smaller are counted, not flagged; false alarms and detection at 2 and 6",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.regions",
        "SCATTER_RATE",
        5e-4,
        Basis.MEASURED,
        "share of isolated pixels flagged together",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.regions",
        "EDGE_BAND_RATE",
        0.08,
        Basis.MEASURED,
        "share of the one-pixel edge band that may disagree (clean 0-3 %, a one-pixel camera shift over 15 %)",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.regions",
        "LIGHT_PATH_MIN_REGION",
        4,
        Basis.MEASURED,
        "shadow acne (the planted no-offset fault) breaks a surface into specks of 1-2 px",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.compare",
        "LIGHT_PATH_SHIFT_PX",
        0.125,
        Basis.MEASURED,
        "an eighth of a pixel: two renderers tracing the same secondary rays disagree on a side of a shadow's "
        "or reflection's edge only within their rounding of the pixel centre; over 30 random scenes (seed "
        "4242, 160x100) no clean pixel against POV-Ray needed more, while 71 % of the pixels the planted "
        "1 px shadow-edge fault changes and 41 % of the 1 px reflection-edge fault's need more",
        "benchmarks/light_path_shift.py",
    ),
    _T(
        "csgcheck.harness.judge.compare",
        "LIGHT_PATH_DIRECTIONS",
        8,
        Basis.FORMULA,
        "the axes and diagonals: an edge at any angle is moved at least cos(22.5 deg) = 0.92 of the shift "
        "along its normal by one of them",
    ),
    _T(
        "csgcheck.harness.judge.flags",
        "FLOAT32_EPS",
        2.0**-23,
        Basis.FORMULA,
        "numpy.finfo(float32).eps: the AOVs are float32",
    ),
    # --- diagnose.py: the coincidence test and the term attribution
    _T(
        "csgcheck.harness.judge.diagnose",
        "NUDGE",
        1e-4,
        Basis.MEASURED,
        "of the scene's size: resolves every coincidence of the thesis scenes (tests/test_harness.py) and, for "
        "POV-Ray, of goruntu1 moved by 1e7 (tests/test_own_scenes.py), far below a pixel at their views",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "NUDGE_PRECISION",
        4.0,
        Basis.FORMULA,
        "two surfaces each misplaced by up to the renderer's precision may be 2 precisions apart; the nudge is "
        "twice that",
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "MAX_NUDGE",
        1e-2,
        Basis.FORMULA,
        "1 % of the scene's size is over a pixel for a scene of 100 px or more on screen: a nudge beyond it "
        "moves what it should only separate",
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "COINCIDENCE",
        1e-6,
        Basis.FORMULA,
        "the reference's CSG tolerance in fp32 (RenderRequest.csg_tolerance default 1e-6 of the scene's size)",
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "COINCIDENT_SHARE",
        0.5,
        Basis.MEASURED,
        "share of a region whose hits lie on two surfaces",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "RESOLVED_SHARE",
        0.9,
        Basis.MEASURED,
        "share of a region the nudge (or a union) must account for",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "TERM_SHARE",
        0.9,
        Basis.MEASURED,
        "share of a region a term must account for",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "SELECTIVE_SHARE",
        0.5,
        Basis.MEASURED,
        "a term mattering over more of the foreground locates nothing (ambient, the checker)",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "SPECULAR_CUT",
        0.6,
        Basis.THESIS,
        "thesis §3: the specular term only where N.H > 0.6",
    ),
    _T(
        "csgcheck.harness.judge.diagnose",
        "CUT_CHECK_TOLERANCE",
        1e-3,
        Basis.FORMULA,
        "float32 AOVs move N.H by about 1e-6, GLOSS 250 makes that 2.5e-4 of the highlight: 4 times below",
    ),
    # --- silhouette.py: edges moved
    _T(
        "csgcheck.harness.judge.silhouette",
        "MAX_SHIFT_PX",
        0.05,
        Basis.MEASURED,
        "0.000 px between the reference and POV-Ray on every primitive of the 14 report scenes; a sphere 1 % "
        "larger moves 0.1-0.25 px",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.silhouette",
        "MIN_LENGTH",
        40,
        Basis.FORMULA,
        "2 / MAX_SHIFT_PX: one pixel of rounding along a shorter edge reads as half the allowance",
    ),
    _T(
        "csgcheck.harness.judge.silhouette",
        "CROFTON_SHORTFALL",
        4 / 3.141592653589793,
        Basis.FORMULA,
        "Cauchy-Crofton: an edge along the pixel grid is measured pi/4 of its length",
    ),
    # --- plausibility.py: a picture that shows the scene
    _T(
        "csgcheck.harness.judge.plausibility",
        "MIN_SHOWN",
        0.5,
        Basis.MEASURED,
        "least share of the must-be-covered pixels a picture shows",
        RATES,
    ),
    _T(
        "csgcheck.harness.judge.plausibility",
        "MAX_STRAY",
        0.01,
        Basis.MEASURED,
        "largest share of foreground where the scene cannot be",
        RATES,
    ),
    # --- allowance.py: a tessellated renderer's mesh against the scene's true surface
    _T(
        "csgcheck.harness.judge.allowance",
        "ON_SURFACE",
        2.0**-24,
        Basis.FORMULA,
        "a float32 ulp of a primitive's reach (its centre's distance from the origin plus its size): both "
        "tessellated renderers draw in float32, so nothing finer shows (the translators' worst, a cone's axis "
        "frame in lamp_near_eye, 7e-9 of its reach)",
    ),
    _T(
        "csgcheck.harness.judge.allowance",
        "CHORD_SLACK",
        1e-6,
        Basis.FORMULA,
        "the asked tessellation's deviation and the drawn mesh's, measured at its chords, are one number "
        "computed two ways in float64 (within 8e-10 over the bundled scenes at 320x200); a thousandfold margin",
    ),
    _T(
        "csgcheck.harness.judge.allowance",
        "CHUNK",
        1 << 17,
        Basis.FORMULA,
        "triangles measured at a time: about 60 MiB of float64 points, whatever the sphere's segments",
    ),
    # --- witness.py: the imported scene against OpenSCAD's own mesh of the model
    _T(
        "csgcheck.harness.judge.witness",
        "MIN_COSINE",
        0.25,
        Basis.FORMULA,
        "a mesh inside its surface by d lies up to d / cos farther along a ray; beyond 75 degrees from the "
        "normal a pixel is an edge's, judged by the silhouette",
    ),
    _T(
        "csgcheck.harness.judge.witness",
        "DEPTH_PRECISION",
        2.0**-16,
        Basis.FORMULA,
        "128 times the float32 rounding (2^-23) of Embree's hit distance and of the reference's depth AOV",
    ),
    # --- openscad_limits.py: the eye inside a solid, per ray
    _T(
        "csgcheck.harness.renderers.openscad_limits",
        "HIT_SLACK",
        2.0**-16,
        Basis.FORMULA,
        "256 times the float32 rounding of the reference's depth AOV (2^-24), against which a float64 "
        "breakpoint of the same surface is compared",
    ),
    _T(
        "csgcheck.harness.renderers.openscad_limits",
        "EYE_CHUNK",
        4096,
        Basis.FORMULA,
        "rays asked at a time: a few breakpoints a primitive each, a few MiB of points per chunk",
    ),
    # --- compare.py
    _T(
        "csgcheck.harness.judge.compare",
        "COVERAGE_FLOOR",
        0.25,
        Basis.MEASURED,
        "a quarter of the model's pixels judged pixel by pixel: on make report's scenes at 320x200 the lowest "
        "is POV-Ray on g1_scaled_1e4 at 45 % (38 % of its frame beyond POV-Ray's MAX_DISTANCE), then the "
        "sphereflake chain's tessellated renderers at 53 %; a frame wholly predicted (OpenSCAD with the eye "
        "inside both cylinders of a bowl) compares none",
        "benchmarks/coverage.py",
    ),
    _T(
        "csgcheck.harness.judge.compare",
        "MIN_MODEL_SHARE",
        0.002,
        Basis.MEASURED,
        "0.2 % of the window, 128 px at 320x200: the smallest model of the bundled scenes (far_small_sphere) "
        "shows on 0.49 %; cameras that missed an imported model showed it on 0 to 6 px of 19,200",
        "benchmarks/coverage.py",
    ),
    _T(
        "csgcheck.harness.judge.compare",
        "COMPARE_BYTES_PER_PIXEL",
        800,
        Basis.MEASURED,
        "tracemalloc peak of compare (goruntu1, every renderer): 756 at 320x200, 683 at 640x400",
        MEMORY,
    ),
    # --- POV-Ray (renderers/povray_limits.py)
    _T(
        "csgcheck.harness.renderers.povray_limits", "POV_MAX_DISTANCE", 1.0e7, Basis.TOOL, "POV-Ray configbackend.h:168"
    ),
    _T("csgcheck.harness.renderers.povray_limits", "POV_MIN_HIT", 1.0e-4, Basis.TOOL, "POV-Ray configbackend.h:170"),
    _T(
        "csgcheck.harness.renderers.povray_limits", "POV_SPHERE_EPSILON", 1.0e-10, Basis.TOOL, "POV-Ray spheres.cpp:221"
    ),
    _T("csgcheck.harness.renderers.povray_limits", "POV_EPSILON", 1.0e-10, Basis.TOOL, "POV-Ray frame.h EPSILON"),
    _T(
        "csgcheck.harness.renderers.povray_limits",
        "POV_POLYGON_ZERO_TOLERANCE",
        1.0e-10,
        Basis.TOOL,
        "POV-Ray polygon.cpp Compute_Polygon ZERO_TOLERANCE",
    ),
    _T(
        "csgcheck.harness.renderers.povray_limits",
        "RELATIVE_PRECISION",
        2.0**-50,
        Basis.TOOL,
        "POV-Ray intersects in double (DBL, frame.h): a few ulps of 2^-52",
    ),
    _T(
        "csgcheck.harness.renderers.povray_limits",
        "POV_SIZE_RANGE",
        (0.1, 1e3),
        Basis.FORMULA,
        "100 SHADOW_TOLERANCE (1e-3): below, the tolerance is over 1 % of the scene; MAX_DISTANCE (1e7) / 1e4: "
        "above, a view 1e4 scene sizes deep (a ground's horizon) reaches POV-Ray's cut-off",
    ),
    # --- OpenSCAD (renderers/openscad_limits.py)
    _T("csgcheck.harness.renderers.openscad_limits", "SCAD_NEAR", 0.1, Basis.TOOL, "OpenSCAD src/GLView.cc:93"),
    _T("csgcheck.harness.renderers.openscad_limits", "SCAD_FAR", 100.0, Basis.TOOL, "OpenSCAD src/GLView.cc:93"),
    _T(
        "csgcheck.harness.renderers.openscad_limits",
        "FLOAT32_ERROR",
        2.0**-22,
        Basis.FORMULA,
        "a few float32 ulps (2^-24) of a vertex after the eye is subtracted (src/renderer.cc:137-169)",
    ),
    _T(
        "csgcheck.harness.renderers.openscad_limits",
        "GL_SUBPIXEL",
        1.0 / 16,
        Basis.TOOL,
        "OpenGL 2.1 specification, implementation-dependent values: SUBPIXEL_BITS at least 4",
    ),
    # --- the mesh caster (renderers/mesh.py)
    _T(
        "csgcheck.harness.renderers.mesh",
        "RELATIVE_PRECISION",
        2.0**-23,
        Basis.FORMULA,
        "float32 vertices and Embree: ulp 2^-23",
    ),
    _T(
        "csgcheck.harness.renderers.mesh",
        "ILL_CONDITIONED",
        2.0**-16,
        Basis.FORMULA,
        "128 float32 ulps of a hit's distance (t_error_bound): beyond, the triangle is intersected in float64",
    ),
    _T(
        "csgcheck.harness.renderers.mesh",
        "_EPS32",
        2.0**-23,
        Basis.FORMULA,
        "numpy.finfo(float32).eps: Embree's float32",
    ),
    _T(
        "csgcheck.harness.renderers.mesh",
        "MAX_SLAB_RADIUS",
        1000.0,
        Basis.FORMULA,
        "a half-space's slab reaches 1000 scene sizes: its cut beyond is predicted (regions.slab_band)",
    ),
    _T(
        "csgcheck.harness.renderers.mesh",
        "BOX_MARGIN",
        1,
        Basis.FORMULA,
        "pixels around a triangle's projected box (candidate_rays): covers the float64 rounding of the "
        "projection and of the rays; the casts are bit-identical to trying every ray (tests/test_mesh_cast.py)",
    ),
)


def lookup(module: str, name: str) -> Threshold | None:
    """The table's entry for ``module.name``, or None."""
    return next((t for t in TABLE if t.module == module and t.name == name), None)
