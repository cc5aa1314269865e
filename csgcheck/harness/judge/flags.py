"""The judge's words: what disagrees (:class:`Category`), how (:class:`Kind`), why
(:class:`Diagnosis`) and what follows (:class:`Verdict`), and one disagreement, a
:class:`Flag`. Stage 0 of the judge (:mod:`csgcheck.harness.judge`): every stage may use
these; they use no stage. Where flags come from is :mod:`.regions`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

#: Colour difference (largest channel, linear) that counts as a shading disagreement.
SHADING_THRESHOLD = 2 / 255
FLOAT32_EPS = float(np.finfo(np.float32).eps)


class Category(StrEnum):
    """What disagrees: which surface a pixel shows, or its colour."""

    CLASSIFICATION = "classification"
    SHADING = "shading"


class Kind(StrEnum):
    """The shape of a disagreement."""

    REGION = "region"  # a connected region
    SCATTERED = "scattered"  # many isolated pixels
    EDGE_BAND = "edge-band"  # too much of the one-pixel edge band
    EDGE_SHIFT = "edge-shift"  # a silhouette moved on average (csgcheck/harness/judge/silhouette.py)
    PLAUSIBILITY = "plausibility"  # a picture that does not show the scene
    PRESENCE = "presence"  # a primitive one picture shows and the other nowhere, however small
    TESSELLATION = "tessellation"  # a mesh off its primitive's true surface, or coarser than asked (judge/allowance.py)
    SHARED = "shared"  # independent renderers agree with each other against the reference (judge/cross.py)


class Diagnosis(StrEnum):
    """Why two renderers disagree; the value is how the report words it. The explained ones
    are causes computed from the scene and the other renderer's documented behaviour."""

    UNEXPLAINED = "unexplained"
    COINCIDENT_SURFACES = "coincident surfaces"
    UNITED_SURFACES = "one surface of a union, two names"
    COINCIDENT_TIE = "coincident surfaces, a tie broken differently"
    #: coincident faces of two operands the nudge moves alike (two subtrahends' floors), told
    #: apart by nudging one of them alone (diagnose.diagnose_classification)
    COINCIDENT_ONE_OPERAND = "coincident surfaces, one operand nudged"
    CANNOT_DECIDE = "cannot decide here"
    SPECULAR_CUT = "specular cut"
    COINCIDENT_SHADOW_RAYS = "coincident surfaces in shadow rays"
    POV_TOLERANCES = "POV-Ray's absolute tolerances"
    POV_DROPPED_POLYGON = "POV-Ray's degenerate polygons left out"
    POV_INSIDE_SOLID = "POV-Ray's shading inside a solid"
    POV_ABSOLUTE_SIZE = "POV-Ray's absolute lengths (the scene rescaled agrees)"
    LIGHT_PATH_EDGE = "on an edge of a reflection, shadow or tile"
    #: a tessellated renderer moves the boundary of two surfaces that pass closer to each
    #: other than their meshes' deviations (surfaces that touch, tangent: diagnose.within_deviations)
    WITHIN_DEVIATIONS = "surfaces within their tessellations' deviations"
    #: a tessellated renderer loses a lamp where it grazes a curved surface whose facets face
    #: away from it (its shadow rays leave the facet's plane; the reference without that lamp agrees)
    SHADOW_TERMINATOR = "a faceted surface's shadow terminator"
    #: a renderer whose surfaces are one-sided draws one seen from behind (the eye inside a
    #: solid) black, as its documented rule says
    ONE_SIDED = "a one-sided surface seen from behind"
    #: a float32 ray test on ill-conditioned triangles, where a float64 cast of the same mesh
    #: agrees with the reference
    FLOAT32_RAY_TEST = "a float32 ray test on ill-conditioned triangles"
    #: attributed, not explained: one shading term (``Flag.term``) accounts for it
    TERM = "term"
    #: attributed, not explained: it lies where one term (``Flag.term``) matters
    TERM_REGION = "term region"
    #: attributed, not explained: the other renderer's colour is the reference's with one
    #: term (``Flag.term``) scaled (an ambient counted twice, a diffuse term lost)
    TERM_SCALE = "term scaled"
    #: two or more independent renderers (``lineage``, judge/cross.py) agree with each other
    #: and disagree with the reference here: never explained, it fails the run
    LIKELY_REFERENCE_BUG = "likely reference bug"
    #: an explanation an independent renderer contradicts: it shows what this renderer shows,
    #: not the reference (judge/cross.py); not an explanation
    CONTRADICTED = "explanation contradicted by an independent renderer"


class Verdict(StrEnum):
    """What a flag means for the run (issue 22): explained by a cause computed from the
    scene and the renderer's documented behaviour; undecided, where the renderer's own
    precision cannot tell the answer and no render decides it (shown and counted apart:
    nothing is claimed there either way; ``--fail-undecided`` makes it fail the run); or
    unexplained, which fails the run."""

    EXPLAINED = "explained"
    UNDECIDED = "undecided"
    UNEXPLAINED = "unexplained"


class Status(StrEnum):
    """A scene's outcome, the worst that holds (issue 39): a renderer failed; a flag is
    unexplained; a flag is undecided; too little was compared to say anything (the model
    shows on too few pixels, or no renderer but the reference was checked: never "agree",
    and a run fails on it); every flag explained; nothing to flag."""

    FAILED = "renderer failed"
    UNEXPLAINED = "unexplained"
    UNDECIDED = "undecided"
    NOT_CHECKED = "not checked"
    EXPLAINED = "explained"
    AGREE = "agree"


#: Diagnoses that decide nothing: the question is beyond what the renderer can answer.
UNDECIDING = frozenset({Diagnosis.CANNOT_DECIDE})

#: Diagnoses that say the scene leaves the answer open to every renderer, not that one tool
#: is off: which of two coincident (or united) surfaces shows or a feeler meets first, which
#: side of a light-path edge a pixel centre takes, surfaces closer than the tessellations'
#: deviations, a question no nudge decides; and the specular cut, the thesis's own model,
#: which the reference checks against its formula (``compare._specular_cut_check``). Two
#: independent renderers that both differ from the reference there are no evidence against
#: it (judge/cross.py leaves these pixels out of a shared disagreement).
SCENE_TIES = frozenset(
    {
        Diagnosis.COINCIDENT_SURFACES,
        Diagnosis.UNITED_SURFACES,
        Diagnosis.COINCIDENT_TIE,
        Diagnosis.COINCIDENT_ONE_OPERAND,
        Diagnosis.CANNOT_DECIDE,
        Diagnosis.COINCIDENT_SHADOW_RAYS,
        Diagnosis.LIGHT_PATH_EDGE,
        Diagnosis.WITHIN_DEVIATIONS,
        Diagnosis.SPECULAR_CUT,
    }
)


class Witnessing(StrEnum):
    """What the other renderers say of an explained flag (issue 42, judge/cross.py): an
    independent renderer compared its pixels and agrees with the reference there; none
    compared them (the explanation rests on its own evidence alone); or one shows what this
    renderer shows, not the reference (the flag is then unexplained)."""

    WITNESSED = "witnessed"
    NONE = "no witness"
    CONTRADICTED = "contradicted"


@dataclass
class Flag:
    """One disagreement: what, where, between which primitives, and why."""

    category: Category
    renderer: str
    kind: Kind
    area: int
    box: tuple[int, int, int, int]  # x0, y0, x1, y1 inclusive
    sides: list[dict[str, object]] = field(default_factory=list)
    diagnosis: Diagnosis = Diagnosis.UNEXPLAINED
    explained: bool = False
    detail: str = ""
    mask: np.ndarray | None = field(default=None, repr=False)
    #: the shading term a TERM or TERM_REGION diagnosis names
    term: str | None = None
    #: advice beside the flag from the renderer's adapter (``hints``, e.g. a declaration that
    #: looks wrong): shown with it, never part of its verdict or its key
    hints: list[str] = field(default_factory=list)
    #: a SHARED flag's: the renderers (their labels) that agree with each other against the reference
    shared_by: tuple[str, ...] = ()
    #: an explained (or contradicted) flag's witnesses (:class:`Witnessing`, judge/cross.py)
    witness: Witnessing | None = None
    #: the witnesses' evidence, as the report words it (``witnessed by OpenSCAD (97 % ...)``)
    witness_detail: str = ""

    def __post_init__(self):
        self.category, self.kind = Category(self.category), Kind(self.kind)

    @property
    def verdict(self) -> Verdict:
        """Explained, undecided or unexplained (:class:`Verdict`)."""
        if self.diagnosis in UNDECIDING:
            return Verdict.UNDECIDED
        return Verdict.EXPLAINED if self.explained else Verdict.UNEXPLAINED

    @property
    def diagnosis_text(self) -> str:
        """The diagnosis as the report words it (``shadows term``)."""
        if self.diagnosis is Diagnosis.TERM:
            return f"{self.term} term"
        if self.diagnosis is Diagnosis.TERM_REGION:
            return f"in the {self.term} region"
        if self.diagnosis is Diagnosis.TERM_SCALE:
            return f"{self.term} term scaled"
        if self.diagnosis is Diagnosis.LIKELY_REFERENCE_BUG and self.shared_by:
            *rest, last = self.shared_by
            return f"{self.diagnosis.value} (shared by {', '.join(rest) + ' and ' if rest else ''}{last})"
        return self.diagnosis.value

    def key(self) -> str:
        """Identity for baseline comparison: renderer, category, diagnosis (by its code, not
        its wording), main primitives."""
        top = self.sides[0] if self.sides else {}
        code = self.diagnosis.name + (f":{self.term}" if self.term else "")
        return f"{self.renderer}/{self.category.value}/{code}/{top.get('reference', '')}|{top.get('other', '')}"

    def to_json(self) -> dict[str, object]:
        return {
            "category": self.category.value,
            "renderer": self.renderer,
            "kind": self.kind.value,
            "area": self.area,
            "box": list(self.box),
            "sides": self.sides,
            "diagnosis": self.diagnosis_text,
            "diagnosis_code": self.diagnosis.name,
            "term": self.term,
            "explained": self.explained,
            "verdict": self.verdict.value,
            "detail": self.detail,
            "hints": list(self.hints),
            "shared_by": list(self.shared_by),
            "witness": self.witness.value if self.witness is not None else None,
            "witness_detail": self.witness_detail,
            "key": self.key(),
        }
