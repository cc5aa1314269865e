"""The renderers as one another's witnesses (issue 42, csgcheck/harness/judge/cross.py): a
fault of the reference that two independent renderers see alike is one "likely reference
bug" flag, whatever either one's limits explain; an explanation that an independent renderer
contradicts is no explanation; an explanation no independent renderer compared says so."""

from __future__ import annotations

import pytest

from csgcheck import scenes
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Category, Diagnosis, Verdict
from csgcheck.harness.renderers import ContractError, ExternalRenderer, MeshCaster, PovRay, RenderCache, load_config
from csgcheck.harness.renderers.predictor import Explanation, Predictor
from csgcheck.harness.report.baseline import coverage_text
from csgcheck.harness.report.ci import flag_line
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
    cmp = compare(scenes.load("features"), RenderRequest(size=(48, 30)), ["ref", "pov"])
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
