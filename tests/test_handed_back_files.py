"""Issue 40: the content of a file a user's renderer hands back is never quoted. An ``ids.npy``
hard-linked to another file (``/etc/passwd``) had its first bytes shown on the page, in
``summary.json`` and on the console (numpy's "expected b'\\x93NUMPY', got b'root:x'"); now the
failure says what was wrong without the bytes (csgcheck/harness/renderers/external.py,
csgcheck/scenes/images.py)."""

from __future__ import annotations

import json
import sys

import pytest

from csgcheck.harness.cli import main

SECRET = "TOPSECRET-4711"

_SCRIPT = """\
import os, shutil, sys, pathlib
import numpy as np
from csgcheck.scenes import images
out, secret, which = pathlib.Path(sys.argv[1]), sys.argv[2], sys.argv[3]
if which == 'ids.npy':
    images.write(out / 'colour.png', np.arange(30 * 48 * 3, dtype=np.uint8).reshape(30, 48, 3))
try:
    os.link(secret, out / which)  # a hard link: a regular file, not a symbolic link
except OSError:  # another file system: the same bytes all the same
    shutil.copy(secret, out / which)
"""


@pytest.mark.parametrize(
    ("handed_back", "expected"),
    [
        ("ids.npy", "ids.npy is not a .npy file: its first 6 bytes are not \\x93NUMPY"),
        ("colour.png", "not a PNG: its first 8 bytes are not the PNG signature"),
    ],
)
def test_a_handed_back_file_linked_to_a_secret_is_not_quoted(tmp_path, capsys, handed_back, expected):
    secret = tmp_path / "passwd"
    secret.write_text(f"root:x:0:0:{SECRET}:/root:/bin/bash\n" * 4)
    script = tmp_path / "linker.py"
    script.write_text(_SCRIPT)
    out = tmp_path / "page"
    declaration = f"mine={sys.executable} {script} {{out}} {secret} {handed_back}"
    code = main(
        ["compare", "goruntu2", "--size", "48x30", "--renderers", "ref,mine", "--renderer", declaration]
        + ["--out", str(out)]
    )
    console = capsys.readouterr()
    assert code == 3, console
    assert expected in console.out, console
    summary = json.loads((out / "summary.json").read_text())
    assert expected in summary["failures"]["mine"]
    shown = [console.out, console.err] + [p.read_text(errors="replace") for p in out.iterdir() if p.suffix != ".png"]
    for text in shown:
        assert SECRET not in text and "root:x" not in text
