"""Faults planted in the rest of the pipeline (issue 39): the translators, the adapters, the mesh
builder and the importer, not only the reference.

The reference's planted faults (``csgcheck.reference_renderer.faults``) show whether the judge
sees a wrong reference. A fault elsewhere is seen only if the judge checks what that stage hands
on against something the stage did not produce: the mesh against the scene's true surface
(``judge/allowance.py``), POV-Ray's and OpenSCAD's pictures against the reference, the imported
scene against OpenSCAD's own mesh of the model (``judge/witness.py``). Each fault here is a
stage of the pipeline given a wrong input or made to hand on a wrong output, at that stage's
boundary (a wrapper of the built-in renderer, or the importer's own planted faults), so the
production code stays as it is, as the reference's faults do.

For each fault and scene the self-test (``csgcheck selftest``) asks whether the fault changes
what that stage's renderer draws (a region of at least ``regions.MIN_AREA`` pixels off the edge
band where its IDs differ from its clean render, or a silhouette moved by more than two exact
renderers' may, ``silhouette.MAX_SHIFT_PX``, on balance or either way; a mesh fault also where
it measures: the allowance check sees a mesh coarser than asked that no pixel shows), and if it
does, that the comparison flags that renderer (the importer's: its witness) unexplained.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from csgcheck.harness.judge import silhouette
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Category
from csgcheck.harness.judge.regions import MIN_AREA
from csgcheck.harness.renderers import RenderCache, builtin, scratch
from csgcheck.harness.renderers.interface import RenderOutput
from csgcheck.harness.studies import selftest
from csgcheck.scenes import Scene
from csgcheck.scenes.model import Sphere
from csgcheck.scenes.request import RenderRequest


class Stage(StrEnum):
    """Where in the pipeline a fault is planted."""

    TRANSLATOR = "translator"
    ADAPTER = "adapter"
    MESH = "mesh builder"
    IMPORTER = "importer"


@dataclass(frozen=True)
class StageFault:
    """One planted fault: its name, stage, the built-in renderer whose stage it is in (the
    importer's: every renderer draws its scene, and its witness sees it), and what it does."""

    name: str
    stage: Stage
    renderer: str
    what: str


#: The pipeline's planted faults.
STAGE_FAULTS: tuple[StageFault, ...] = (
    StageFault("mesh-sphere-larger", Stage.MESH, "mesh", "the mesh builder draws every sphere 3 % too large"),
    StageFault(
        "mesh-fewer-segments", Stage.MESH, "mesh", "the mesh builder uses about 0.7 times the segments asked for"
    ),
    StageFault("pov-sphere-larger", Stage.TRANSLATOR, "pov", "the POV-Ray translation writes every sphere 1 % larger"),
    StageFault(
        "scad-fewer-fragments",
        Stage.TRANSLATOR,
        "scad",
        "the OpenSCAD translation gives curved primitives about 0.7 times the fragments asked for",
    ),
    StageFault(
        "pov-ids-swapped", Stage.ADAPTER, "pov", "the POV-Ray adapter decodes two primitives' IDs the other way round"
    ),
    StageFault("import-angles", Stage.IMPORTER, "ref", "the importer reads each multmatrix's rotation the other way"),
    StageFault("import-radius", Stage.IMPORTER, "ref", "the importer reads a sphere's r as its diameter"),
)
BY_NAME = {f.name: f for f in STAGE_FAULTS}
#: The tolerance a fewer-segments fault builds for, in multiples of the one asked: the
#: segments of a circle go as the inverse square root of the tolerance, 2.04^-0.5 = 0.7.
COARSER = 2.04


class Faulty:
    """A built-in renderer with one fault planted at its stage (:data:`STAGE_FAULTS`): every
    attribute its own (its model, predictors, precision) but its name, label and render."""

    def __init__(self, fault: StageFault):
        self._inner = builtin(fault.renderer)
        self.fault = fault
        self.name = f"{fault.renderer}+{fault.name}"  # its renders apart from the clean ones in a cache
        self.label = f"{self._inner.label} with {fault.name}"

    def __getattr__(self, attr: str):
        return getattr(self._inner, attr)

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        name = self.fault.name
        if name in ("mesh-sphere-larger", "pov-sphere-larger"):
            factor = 1.03 if name.startswith("mesh") else 1.01
            prims = tuple(
                dataclasses.replace(p, radius=p.radius * factor) if isinstance(p, Sphere) else p
                for p in scene.primitives
            )
            out = self._inner.render(dataclasses.replace(scene, primitives=prims), request)
        elif name in ("mesh-fewer-segments", "scad-fewer-fragments"):
            asked = request.resolved(scene).tessellation_px
            out = self._inner.render(scene, request.replace(tessellation_px=asked * COARSER))
            out = dataclasses.replace(out, tolerance_px=asked)  # it says it was asked for what it was
        elif name == "pov-ids-swapped":
            out = self._inner.render(scene, request)
            if out.ok and out.ids is not None:
                out = dataclasses.replace(out, ids=_swapped(out.ids))
        else:
            raise ValueError(f"{name}: not a fault of a renderer's stage")
        return dataclasses.replace(out, renderer=self.name)


def _swapped(ids: np.ndarray) -> np.ndarray:
    """``ids`` with its two most common primitives' indices exchanged."""
    shown, counts = np.unique(ids[ids >= 0], return_counts=True)
    if len(shown) < 2:
        return ids
    a, b = shown[np.argsort(-counts)[:2]]
    out = ids.copy()
    out[ids == a], out[ids == b] = b, a
    return out


@dataclass(frozen=True)
class StageRow:
    """One stage fault planted in one scene."""

    scene: str
    fault: str
    stage: Stage
    #: the largest region (pixels) where the faulty stage's render differs from its clean one
    changed: int
    #: whether the fault must be caught here (it changes the picture, or a mesh it measures)
    relevant: bool
    #: the kinds of the unexplained flags against the faulty stage's renderer (or the witness)
    kinds: tuple[str, ...]
    seconds: float

    @property
    def caught(self) -> bool:
        return bool(self.kinds)

    @property
    def ok(self) -> bool:
        return self.caught or not self.relevant

    def to_json(self) -> dict[str, object]:
        return {**dataclasses.asdict(self), "stage": self.stage.value, "caught": self.caught, "ok": self.ok}


def run(
    scene: Scene,
    faults=STAGE_FAULTS,
    size: tuple[int, int] | None = (320, 200),
    precision: str = "fp64",
    cache: RenderCache | None = None,
    progress=None,
) -> list[StageRow]:
    """Plant each of ``faults`` in ``scene``'s pipeline and compare (module docstring)."""
    cache = cache if cache is not None else RenderCache()
    request = RenderRequest(size=size, precision=precision)
    rows = []
    for fault in faults:
        t0 = time.perf_counter()
        row = (
            _importer(scene, fault, request, cache)
            if fault.stage is Stage.IMPORTER
            else _renderer(scene, fault, request, cache)
        )
        rows.append(dataclasses.replace(row, seconds=time.perf_counter() - t0))
        if progress:
            progress(rows[-1])
    return rows


def _renderer(scene: Scene, fault: StageFault, request: RenderRequest, cache: RenderCache) -> StageRow:
    faulty = Faulty(fault)
    cmp = compare(scene, request, ["ref", faulty], cache=cache)
    clean = cache.render(builtin(fault.renderer), scene, cmp.request)
    out = cmp.outputs[faulty.name]
    px, moved = 0, 0.0
    if clean.ok and out.ok and clean.ids is not None:
        px = selftest.changed_pixels(clean, out, colour=False)
        shifts = silhouette.shifts(out.ids, clean.ids, np.zeros(clean.ids.shape, bool))
        moved = max((max(abs(s.pixels), s.unsigned) for s in shifts), default=0.0)
    measured = fault.stage is Stage.MESH and any(p.kind in ("SPHERE", "CONE", "CYLINDER") for p in scene.primitives)
    relevant = px >= MIN_AREA or moved > silhouette.MAX_SHIFT_PX
    relevant |= measured and (fault.name != "mesh-sphere-larger" or _has_sphere(scene))
    kinds = tuple(sorted({f.kind.value for f in cmp.unexplained if f.renderer == faulty.name}))
    return StageRow(scene.name, fault.name, fault.stage, px, relevant, kinds, 0.0)


def _has_sphere(scene: Scene) -> bool:
    return any(isinstance(p, Sphere) for p in scene.primitives)


def _importer(scene: Scene, fault: StageFault, request: RenderRequest, cache: RenderCache) -> StageRow:
    """The scene written as an OpenSCAD program of its own primitives
    (``translators.scad_native``), imported with the fault and compared, with the witness of
    that program (OpenSCAD's own mesh of it), against the reference."""
    from csgcheck.harness.renderers import openscad
    from csgcheck.translators import scad_native

    with scratch.folder("import") as tmp:
        model = Path(tmp, f"{scene.name}.scad")
        model.write_text(scad_native.translate(scene).text)
        text = openscad.model_text(model)  # exported once, read clean and with the fault
        imported = openscad.import_model(model, text=text)
        faulty = openscad.import_model(model, faults=frozenset({fault.name}), text=text).scene
        faulty = dataclasses.replace(faulty, observer=imported.scene.observer, lamps=imported.scene.lamps)
        cmp = compare(faulty, request, ["ref"], cache=cache, witnesses=[openscad.ModelWitness(model, imported)])
        clean = compare(imported.scene, request, ["ref"], cache=cache).ref
    px = selftest.changed_pixels(clean, cmp.ref, colour=False)  # the two imports name their primitives alike
    kinds = tuple(sorted({f.kind.value for f in cmp.unexplained if f.renderer == openscad.ModelWitness.name}))
    return StageRow(scene.name, fault.name, fault.stage, px, px >= MIN_AREA, kinds, 0.0)


def describe(row: StageRow) -> str:
    """One line of the self-test's table of the pipeline's faults."""
    if not row.relevant:
        verdict = "not seen here"
    elif row.caught:
        verdict = f"caught ({', '.join(row.kinds)})"
    else:
        verdict = f"MISSED: no unexplained flag against its stage ({Category.CLASSIFICATION.value} expected)"
    return f"{row.scene:18s} {row.stage.value:12s} {row.fault:22s} {row.changed:7d} px  {verdict}"
