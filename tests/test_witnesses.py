"""The renderers as one another's witnesses (issue 42, csgcheck/harness/judge/cross.py): a
fault of the reference that two independent renderers see alike is one "likely reference
bug" flag, whatever either one's limits explain; an explanation that an independent renderer
contradicts is no explanation; an explanation no independent renderer compared says so."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Category, Diagnosis, Verdict
from csgcheck.harness.renderers import (
    ContractError,
    ExternalRenderer,
    MeshCaster,
    PovRay,
    Reference,
    RenderCache,
    load_config,
)
from csgcheck.harness.renderers.predictor import Explanation, Predictor
from csgcheck.harness.report.baseline import coverage_text
from csgcheck.harness.report.ci import flag_line, outcomes
from csgcheck.scenes.request import RenderRequest

#: Thesis scene 2 with the reference's union and intersection rows of Table 5.1 swapped: a
#: fault POV-Ray and the mesh, which share nothing with the reference or each other, both see.
FAULTY = RenderRequest(size=(48, 30), faults=frozenset({"swap-union-intersection"}))


@pytest.fixture(scope="module")
def cache() -> RenderCache:
    return RenderCache()


@pytest.fixture(scope="module")
def faulty(cache):
    return compare(scenes.load("goruntu2"), FAULTY, ["ref", "pov", "mesh"], cache=cache)


def test_a_reference_fault_two_independent_renderers_see_alike_is_a_likely_reference_bug(faulty, monkeypatch):
    shared = [f for f in faulty.flags if f.kind == "shared"]
    assert shared, [f.to_json() for f in faulty.flags]
    flag = shared[0]
    assert faulty.flags[0] is flag  # before the renderers' own flags and their explanations
    assert flag.renderer == "ref" and flag.category is Category.CLASSIFICATION
    assert flag.diagnosis == "likely reference bug" and flag.verdict is Verdict.UNEXPLAINED
    assert set(flag.shared_by) == {PovRay.label, MeshCaster.label}
    assert "likely reference bug (shared by" in flag.to_json()["diagnosis"]
    assert flag.area >= 3 and faulty.status == "unexplained"
    # POV-Ray and the mesh both show the same primitive there, the reference another
    pov, mesh = faulty.outputs["pov"].ids, faulty.outputs["mesh"].ids
    assert (pov[flag.mask] == mesh[flag.mask]).all() and (pov[flag.mask] != faulty.ref.ids[flag.mask]).all()
    # the reference's JUnit case fails on it, in the words of every other flag's failure
    cases = {o.renderer: o for o in outcomes({"scenes": [faulty.to_json()]}, [])}
    assert any("likely reference bug (shared by" in m for m in cases["ref"].messages) and cases["ref"].failed
    # renderers that share a lineage are one witness, not two: no shared flag then
    from csgcheck.harness.judge import cross

    monkeypatch.setattr(MeshCaster, "lineage", PovRay.lineage)
    assert cross.shared_flags(faulty) == []


class PlantedExplanation(Predictor):
    """A wrong documented limit: every ID disagreement left is POV-Ray's (the faulty
    reference's disagreement with it explained away)."""

    def explain_ids(self, cmp, name, rest):
        return [Explanation(rest.copy(), Diagnosis.POV_TOLERANCES, "planted: every disagreement is POV-Ray's")]


def test_an_explanation_an_independent_renderer_contradicts_is_unexplained(cache, monkeypatch):
    monkeypatch.setattr(PovRay, "predictors", (*PovRay.predictors, PlantedExplanation()))
    cmp = compare(scenes.load("goruntu2"), FAULTY, ["ref", "pov", "mesh"], cache=cache)
    planted = [f for f in cmp.flags if f.renderer == "pov" and "planted" in f.detail]
    assert planted, [f.to_json() for f in cmp.flags]
    contradicted = [f for f in planted if f.to_json().get("witness") == "contradicted"]
    assert contradicted, [f.to_json() for f in planted]
    for flag in contradicted:
        assert flag.verdict is Verdict.UNEXPLAINED
        assert flag.diagnosis == "explanation contradicted by an independent renderer"
        assert flag.detail.startswith("explained as POV-Ray's absolute tolerances")
        assert f"contradicted by {MeshCaster.label} shows what POV-Ray shows" in flag.witness_detail
        assert "contradicted by" in flag_line(flag.to_json(), "POV-Ray")  # the JUnit failure says so
    assert cmp.status == "unexplained"


def test_an_explanation_another_renderer_agrees_with_the_reference_at_is_witnessed():
    cmp = compare(scenes.load("goruntu3"), RenderRequest(size=(64, 40)), ["ref", "pov", "mesh"])
    ids = [f for f in cmp.flags if f.renderer == "pov" and f.category is Category.CLASSIFICATION]
    assert ids and cmp.status == "explained"
    flag = max(ids, key=lambda f: f.area)
    assert flag.diagnosis is Diagnosis.COINCIDENT_SURFACES and flag.verdict is Verdict.EXPLAINED
    assert flag.to_json().get("witness") == "witnessed"
    assert flag.witness_detail.startswith(f"witnessed by {MeshCaster.label}: ")
    assert "of its pixels agree with the reference" in flag.witness_detail
    seen = getattr(cmp.classification["pov"], "witnessed", None)
    assert seen is not None
    assert 0 < seen.witnessed <= seen.explained == sum(f.area for f in ids)
    assert "explanations witnessed" in coverage_text(cmp.to_json(), "pov")


def test_an_explanation_without_a_witness_says_so():
    shared = RenderCache()
    cmp = compare(scenes.load("features"), RenderRequest(size=(48, 30)), ["ref", "pov"], cache=shared)
    explained = [f for f in cmp.flags if f.verdict is Verdict.EXPLAINED]
    assert explained and cmp.status == "explained"  # the status is what it was: a witness is evidence, not a verdict
    for flag in explained:
        assert flag.to_json().get("witness") == "no witness"
        assert flag.to_json()["witness_detail"] == "no witness (no independent renderer compared these pixels)"
        assert flag_line(flag.to_json(), "POV-Ray").endswith(
            "; no witness (no independent renderer compared these pixels)"
        )
    assert getattr(cmp.shading["pov"], "witnessed", None) is not None
    assert cmp.shading["pov"].witnessed.witnessed == 0
    assert "explanations witnessed 0 % of" in coverage_text(cmp.to_json(), "pov")
    # a renderer of the same model compared in colour there witnesses POV-Ray's colour explanations
    again = compare(
        scenes.load("features"), RenderRequest(size=(48, 30)), ["ref", "pov", Faithful("mine")], cache=shared
    )
    cut = [f for f in again.flags if f.renderer == "pov" and f.category is Category.SHADING and f.area >= 3]
    assert cut and all(f.witness_detail.startswith("witnessed by mine: 100 % of its pixels") for f in cut)
    assert again.shading["pov"].witnessed.share == 1.0


def test_each_renderer_declares_what_it_shares(tmp_path):
    from csgcheck.harness.renderers.predictor import lineage_of

    assert lineage_of(PovRay()) == {"pov-translation"} and lineage_of(MeshCaster()) == {"manifold-mesh"}
    mine = ExternalRenderer("mine", ("mine", "{scene}", "{out}"))
    assert lineage_of(mine) == {"mine"}  # none declared: independent of every other
    (tmp_path / "csgcheck.toml").write_text(
        '[renderers.wrap]\ncommand = ["wrap", "{scene}", "{out}"]\nlineage = ["reference"]\n'
        '[renderers.bad]\ncommand = ["bad", "{scene}", "{out}"]\nlineage = [1]\n'
    )
    with pytest.raises(ContractError, match=r"csgcheck.toml:\d+:\d+: renderer bad: lineage \(1,\), expected names"):
        load_config(tmp_path / "csgcheck.toml")
    (tmp_path / "csgcheck.toml").write_text(
        '[renderers.wrap]\ncommand = ["wrap", "{scene}", "{out}"]\nlineage = ["reference"]\n'
    )
    assert lineage_of(load_config(tmp_path / "csgcheck.toml")["wrap"]) == {"reference"}


class Faithful:
    """A renderer of a user's own through the Python API (``interface.Renderer``): the
    thesis's picture of the scene as the reference draws it without faults. It declares no
    lineage, so each one is its own."""

    honours = frozenset({"size"})
    has_ids, waits = True, False

    def __init__(self, name: str):
        self.name = self.label = name

    def version(self) -> str:
        return f"{self.name} (the reference, faithful)"

    def render(self, scene, request):
        out = Reference().render(scene, RenderRequest(size=request.resolved(scene).size))
        return dataclasses.replace(out, renderer=self.name)


def test_a_colour_fault_of_the_reference_two_users_renderers_see_alike_is_shared_in_colour():
    """Two renderers of a user's own against the reference without shadows: the shadows both
    draw are one shared colour disagreement, compared like for like under their models."""
    request = RenderRequest(size=(48, 30), faults=frozenset({"no-shadows"}))
    cmp = compare(scenes.load("goruntu1"), request, ["ref", Faithful("mine"), Faithful("theirs")])
    shared = [f for f in cmp.flags if f.kind == "shared"]
    assert [f.category for f in shared] == [Category.SHADING], [f.to_json() for f in cmp.flags]
    assert set(shared[0].shared_by) == {"mine", "theirs"} and shared[0].verdict is Verdict.UNEXPLAINED
    # where they agree with each other and not with the reference, both are darker: the shadows
    region = shared[0].mask
    for name in ("mine", "theirs"):
        assert (cmp.outputs[name].colour[region].sum(axis=1) < np.clip(cmp.ref.colour[region], 0, 1).sum(axis=1)).all()


def test_a_documented_limit_predicted_before_comparing_names_its_witness():
    """POV-Ray's maximum distance on thesis scene 1 scaled by 1e4: the far ground it drops is
    predicted for it, and the mesh, which has no such limit, agrees with the reference there."""
    cmp = compare(scenes.read(scenes.OWN / "g1_scaled_1e4.rt"), RenderRequest(size=(48, 30)), ["ref", "pov", "mesh"])
    far = [p for p in cmp.predictions if p.renderer == "pov" and p.limit.name == "POV_MAX_DISTANCE"]
    assert far, [p.to_json() for p in cmp.predictions]
    assert far[0].to_json()["witness"].startswith(f"witnessed by {MeshCaster.label}: ")
