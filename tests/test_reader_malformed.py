"""Every file under tests/malformed/ gets its own specific SceneError.

Each file says in its second line what it must produce: ``# expect: LINE:COL: MESSAGE``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main

MALFORMED = sorted((Path(__file__).parent / "malformed").glob("*.rt"))
_EXPECT = re.compile(r"# expect: (\d+):(\d+): (.*)")


def _expectation(path: Path) -> tuple[int, int, str]:
    for line in path.read_text(encoding="utf-8").splitlines()[:3]:
        m = _EXPECT.fullmatch(line)
        if m:
            return int(m.group(1)), int(m.group(2)), m.group(3)
    raise AssertionError(f"{path} has no '# expect:' line")


def test_there_are_at_least_30_malformed_files():
    assert len(MALFORMED) >= 30


@pytest.mark.parametrize("path", MALFORMED, ids=lambda p: p.stem)
def test_malformed_file_gets_its_error(path: Path):
    line, column, message = _expectation(path)
    with pytest.raises(scenes.SceneError) as info:
        scenes.read(path)
    err = info.value
    assert (err.line, err.column, err.message) == (line, column, message)
    assert err.path == str(path)
    assert str(err) == f"{path}:{line}:{column}: {message}"


@pytest.mark.parametrize("path", MALFORMED[::7], ids=lambda p: p.stem)
def test_cli_prints_one_line_and_exits_2(path: Path, capsys):
    line, column, message = _expectation(path)
    assert main(["validate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"{path}:{line}:{column}: error: {message}\n"


def test_unreadable_file_is_a_scene_error(tmp_path: Path, capsys):
    missing = tmp_path / "nope.rt"
    assert main(["validate", str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{missing}:1:1: error: cannot read the file")
    assert err.count("\n") == 1


def test_invalid_utf8_is_located(tmp_path: Path):
    path = tmp_path / "bytes.rt"
    path.write_bytes(b"RESOLUTION\nXRES = 3\xff2\n")
    with pytest.raises(scenes.SceneError) as info:
        scenes.read(path)
    assert (info.value.line, info.value.column) == (2, 9)
    assert "0xff" in info.value.message
