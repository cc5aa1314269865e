"""The Python API is what the README says it is (issue 41, point 9): README's Python examples
run as written (extracted from README.md, in a throwaway project with its own csgcheck.toml), the
renderers are ``renderers=`` (a list, or one name), a size is ``(w, h)`` or ``"WxH"`` and at
least SSIM's 11 x 11, a result's ``repr`` is one short line, every public property says what
it is."""

from __future__ import annotations

import dataclasses
import inspect
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import csgcheck
from csgcheck import scenes

from .contract import SELF_RENDER

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def python_blocks(text: str) -> list[str]:
    """The README's fenced ``python`` blocks."""
    return re.findall(r"^```python\n(.*?)^```", text, re.M | re.S)


def inline_calls(text: str) -> list[str]:
    """The README's inline code that calls the API (``csgcheck.check(...)``)."""
    return re.findall(r"`(csgcheck\.check\([^`]*\))`", text)


def test_the_readme_has_the_examples_this_test_runs():
    assert len(python_blocks(README)) == 1 and "csgcheck.assert_clean(" in python_blocks(README)[0]
    assert inline_calls(README) == ['csgcheck.check(scene, ["mine"], size=(160, 100))']


def test_the_readmes_python_runs_as_written(tmp_path):
    """The fixture example in a project whose csgcheck.toml declares ``mine`` (``csgcheck
    render``, the reference through the contract) and holds ``tests/scenes/my_scene.rt``; the
    inline call with the attributes the README names."""
    project = tmp_path / "project"
    (project / "tests" / "scenes").mkdir(parents=True)
    shutil.copy(scenes.LIBRARY / "goruntu2.rt", project / "tests" / "scenes" / "my_scene.rt")
    command = "[" + ", ".join(f'"{a}"' for a in SELF_RENDER) + "]"
    (project / "csgcheck.toml").write_text(f'[renderers.mine]\ncommand = {command}\ncolour = "linear"\n')
    (project / "test_readme_block.py").write_text(python_blocks(README)[0])
    call = inline_calls(README)[0]
    (project / "test_readme_inline.py").write_text(
        "import csgcheck\n\n\n"
        "def test_inline(tmp_path):\n"
        '    scene = "goruntu1"\n'
        f"    result = {call}\n"
        "    assert result.status == 'agree' and result.flags == [] and result.unexplained == []\n"
        "    result.assert_clean()\n"
        "    assert result.write(tmp_path / 'page').is_file()\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["PYTHONPATH"] = str(ROOT)  # this checkout's csgcheck, not another install's
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=", "--rootdir", str(project)],
        cwd=project,
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "2 passed" in proc.stdout


def test_renderers_is_a_keyword_a_list_or_one_name():
    params = inspect.signature(csgcheck.check).parameters
    assert "renderers" in params and "renderers_" not in params
    assert [r.name for r in csgcheck.renderers("pov")] == ["ref", "pov"]
    assert [r.name for r in csgcheck.renderers(["pov", "mesh"])] == ["ref", "pov", "mesh"]
    with pytest.raises(ValueError, match="unknown renderer 'nosuch'"):
        csgcheck.check("goruntu2", renderers="nosuch", size=(64, 40))


@pytest.mark.parametrize(
    ("size", "message"),
    [
        ((8, 5), "size 8x5: at least 11x11 for SSIM"),
        ("10x40", "size 10x40: at least 11x11 for SSIM"),
        ("64by40", "expected (width, height) or 'WxH'"),
        ((64.0, 40), "expected (width, height) or 'WxH'"),
        ((64, 40, 3), "expected (width, height) or 'WxH'"),
        ("99999x40", "each side at most 16384"),
    ],
)
def test_a_size_that_is_not_one_is_one_value_error(size, message):
    with pytest.raises(ValueError, match=re.escape(message)) as info:
        csgcheck.check("goruntu2", "pov", size=size)
    assert "\n" not in str(info.value) and "win_size" not in str(info.value)


def test_a_scene_too_small_for_ssim_says_to_give_a_size():
    small = dataclasses.replace(
        scenes.load("goruntu2"), resolution=dataclasses.replace(scenes.load("goruntu2").resolution, xres=8, yres=5)
    )
    with pytest.raises(ValueError, match=r"^scene goruntu2's XRES x YRES 8x5: at least 11x11 for SSIM .*; give size="):
        csgcheck.check(small, "pov")


def test_a_check_by_keyword_with_a_text_size_has_a_short_repr():
    result = csgcheck.check("goruntu2", renderers="pov", size="64x40")
    assert result.size == (64, 40) and result.scene == "goruntu2" and result.status == "explained"
    text = repr(result)
    assert len(text) < 200 and "\n" not in text, text
    assert text.startswith("<Check goruntu2 at 64x40: explained, 1 flag(s) (0 unexplained, 0 undecided)"), text


def test_every_public_property_and_method_has_a_docstring():
    for name, member in vars(csgcheck.Check).items():
        if name.startswith("_"):
            continue
        doc = member.__doc__ if isinstance(member, property) else getattr(member, "__doc__", None)
        if isinstance(member, property) or callable(member):
            assert doc and doc.strip(), name
    for name in csgcheck.__all__:
        assert getattr(csgcheck, name).__doc__, name
