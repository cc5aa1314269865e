"""The Python<->kernel data layout has one source (csgcheck/reference_renderer/layout.py): no
kernel file defines a layout name itself, and the host's records have the strides the
kernels are told."""

from __future__ import annotations

import re

from csgcheck import scenes
from csgcheck.reference_renderer import build, layout, program
from csgcheck.scenes.request import RenderRequest


def test_no_kernel_file_defines_a_layout_name():
    names = set(layout.defines())
    for path in sorted(build.KERNEL_DIR.glob("*")):
        defined = set(re.findall(r"^\s*#define\s+(\w+)", path.read_text(), re.MULTILINE))
        assert not defined & names, (path.name, sorted(defined & names))


def test_records_have_the_strides_the_kernels_are_told():
    s = scenes.load("goruntu1")  # a CHECKER and a DUZ material
    assert {m.texture for m in s.materials} == {"CHECKER", "DUZ"}
    for m in s.materials:
        assert len(program._material_record(s, m.type)) == layout.MAT_STRIDE
    packed = program.pack(s, RenderRequest(size=(32, 20)))
    assert packed.defines["MAT_STRIDE"] == str(layout.MAT_STRIDE) == "18"
    assert packed.defines["LAMP_STRIDE"] == str(layout.LAMP_STRIDE) == "7"
    assert packed.defines["M_TILE"] == str(layout.MAT_STRIDE - 1)
    assert packed.defines["P_AOVS"] == str(layout.PARAM_COUNT - 1)
    assert packed.defines["P_SKY_RECT"] == str(layout.PARAM_COUNT - 9)
    assert packed.defines["P_PIXEL_DY"] == str(layout.PARAM_COUNT - 10)
    assert packed.defines["P_POV_INSIDE"] == str(layout.PARAM_COUNT - 12)
    # the run-time switches: in the params block, not among the defines
    assert (
        packed.params[layout.PARAM_OFFSETS["SPECULAR_CUT"]] == 0.6
        and packed.params[layout.PARAM_OFFSETS["AOVS"]] == 1.0
    )
    assert not {"SPECULAR_CUT", "NO_AOV", "NO_SHADOWS", "NO_AMBIENT", "NO_LAMP_SPHERES"} & set(packed.defines)


def test_every_kind_and_opcode_is_a_define():
    d = layout.defines()
    assert {int(d[f"K_{k}"]) for k in layout.KIND_NAMES} == set(layout.KINDS.values())
    assert [int(d[f"OP_{k}"]) for k in layout.OPCODES] == list(range(len(layout.OPCODES)))
    assert {layout.OPS[o] for o in "+*-"} == {layout.OP_UNION, layout.OP_INTER, layout.OP_DIFF}


def test_the_judges_variants_share_the_scenes_program():
    """Terms left out, the specular cut and the AOVs are switches of the params block: a
    variant's kernel source is the plain render's (one build), its params are not."""
    from csgcheck.reference_renderer import raycast
    from csgcheck.scenes.request import Specular, Term

    s = scenes.load("features")
    plain = program.pack(s, RenderRequest(size=(32, 20)))
    for changes in (
        {"terms_off": {Term.SHADOWS}},
        {"terms_off": {Term.AMBIENT, Term.LAMPS}},
        {"specular": Specular.BLINN},
        {"aovs": False},
    ):
        variant = program.pack(s, RenderRequest(size=(32, 20), **changes))
        assert raycast.kernel_source(variant) == raycast.kernel_source(plain), changes
        assert not (variant.params == plain.params).all(), changes
