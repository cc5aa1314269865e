"""Writer of canonical ``.RT`` text: ``rt_reader.read_text(write_text(s)) == s``.

Canonical form: the thesis's block order (RESOLUTION, ENVIRONMENT, OBSERVER,
AMBIENTLIGHT, MATERIAL with its CHECK, LAMP, the primitives in model order,
CSG, END), one ``KEY = values`` per line, every key written (``ID`` and
``OUTFILE`` only when set), numbers in Python's shortest round-trip form.
"""

from __future__ import annotations

import itertools
import os
import urllib.parse
from collections.abc import Iterator
from pathlib import Path

from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Plane, Polygon, Primitive, Scene, Sphere

#: The bytes of a path written as themselves by :func:`path_text`: printable ASCII but the
#: space (a header's words are split at spaces) and ``%`` (the escape itself).
_PATH_SAFE = "".join(chr(c) for c in range(0x21, 0x7F) if chr(c) != "%")


def path_text(path: str | os.PathLike) -> str:
    """``path`` as ``.RT`` text can hold it: its bytes (``os.fsencode``: a name that is not
    UTF-8 keeps its bytes) percent-encoded where they are not printable ASCII, a space or
    ``%`` (RFC 3986, section 2.1), so that ``rt_reader`` reads the line back (it refuses any
    other character, a control character such as ESC included) and :func:`text_path` gives
    back the very path.

    Examples
    --------
    >>> path_text("mod\u00e8le 1.csg")
    'mod%C3%A8le%201.csg'
    """
    return urllib.parse.quote_from_bytes(os.fsencode(path), safe=_PATH_SAFE)


def text_path(text: str) -> str:
    """The path :func:`path_text` wrote as ``text`` (``os.fsdecode``: bytes that are not UTF-8
    come back as the surrogates the file system's name gave)."""
    return os.fsdecode(urllib.parse.unquote_to_bytes(text))


def comment_text(line: str) -> str:
    """``line`` as a ``#`` comment ``rt_reader`` reads: each character but printable ASCII and
    the tab written as its Python escape (``\\x1b``, ``\\u00e8``, ``\\udcff`` for a byte of
    a name that is not UTF-8), so that no header a caller passes makes the file unreadable."""
    return "".join(c if " " <= c <= "~" or c == "\t" else c.encode("unicode_escape").decode("ascii") for c in line)


def _num(x: float) -> str:
    return repr(float(x))


def _vals(*xs: float) -> str:
    return " ".join(_num(x) for x in xs)


def _primitive_lines(p: Primitive) -> list[str]:
    lines = [p.kind]
    if isinstance(p, Sphere):
        lines += [f"LOC = {_vals(*p.loc)}", f"RADIUS = {_num(p.radius)}"]
    elif isinstance(p, Box):
        lines += [
            f"LOC = {_vals(*p.loc)}",
            f"V1 = {_vals(*p.v1)}",
            f"V2 = {_vals(*p.v2)}",
            f"V3 = {_vals(*p.v3)}",
        ]
    elif isinstance(p, (Cone, Cylinder)):
        lines += [
            f"LOC = {_vals(*p.loc)}",
            f"DIRECT = {_vals(*p.direct)}",
            f"RADIUS = {_num(p.radius)}",
            f"HEIGHT = {_num(p.height)}",
        ]
    elif isinstance(p, Plane):
        lines += [f"COEF = {_vals(*p.coef)}"]
    elif isinstance(p, Polygon):
        lines += [f"VERTEX = {_vals(*v)}" for v in p.vertices]
    else:
        assert isinstance(p, Ground)
    lines += [f"MATL = {p.matl}", f"NAME = {p.name}"]
    if p.id is not None:
        lines.append(f"ID = {p.id}")
    return lines


def write_text(scene: Scene, header: str | None = None) -> str:
    """Canonical ``.RT`` text of ``scene``; ``header`` lines become ``#`` comments at the top."""
    return "".join(line + "\n" for line in _lines(scene, header))


def _lines(scene: Scene, header: str | None) -> Iterator[str]:
    """The lines of :func:`write_text`, one block at a time (:func:`write` streams them: the
    whole text as a list of lines held about 600 bytes a primitive)."""
    res, env, obs = scene.resolution, scene.environment, scene.observer
    # lines split at line feeds only (splitlines breaks at a form feed, U+2028 and more, and a
    # comment's line broken there would lose its '#'); what else a line holds is escaped
    lines = header.removesuffix("\n").split("\n") if header else []
    out: list[str] = [f"# {comment_text(line)}".rstrip() for line in lines]
    yield from out
    out = ["RESOLUTION"]
    if res.outfile is not None:
        out.append(f"OUTFILE = {res.outfile}")
    out += [
        f"XRES = {res.xres}",
        f"YRES = {res.yres}",
        f"XPITCH = {_num(res.xpitch)}",
        f"YPITCH = {_num(res.ypitch)}",
        f"XRANGE = {_vals(*res.xrange)}",
        f"YRANGE = {_vals(*res.yrange)}",
        "ENVIRONMENT",
        f"LOCLWGT = {_vals(*env.loclwgt)}",
        f"REFLWGT = {_vals(*env.reflwgt)}",
        f"MINWGT = {_vals(*env.minwgt)}",
        f"MAXWGT = {_vals(*env.maxwgt)}",
        f"RDEPTH = {env.rdepth}",
        "OBSERVER",
        f"FLENGTH = {_num(obs.flength)}",
        f"OBSPOS = {_vals(*obs.obspos)}",
        f"ROTATE = {_num(obs.rotate)}",
        f"TILT = {_num(obs.tilt)}",
        "AMBIENTLIGHT",
        f"INTENS = {_vals(*scene.ambient.intens)}",
    ]
    for m in scene.materials:
        out += [
            "MATERIAL",
            f"TYPE = {m.type}",
            f"TEXTURE = {m.texture}",
            f"AMBRFL = {_vals(*m.ambrfl)}",
            f"DIFRFL = {_vals(*m.difrfl)}",
            f"SPCRFL = {_vals(*m.spcrfl)}",
            f"GLOSS = {_num(m.gloss)}",
        ]
        if m.check is not None:
            c = m.check
            out += [
                "CHECK",
                f"TILE1 = {_vals(*c.tile1)}",
                f"TILE2 = {_vals(*c.tile2)}",
                f"TILE = {_num(c.tile)}",
            ]
    yield from out
    out = []
    for lamp in scene.lamps:
        out += [
            "LAMP",
            f"LOC = {_vals(*lamp.loc)}",
            f"RADIUS = {_num(lamp.radius)}",
            f"INTENS = {_vals(*lamp.intens)}",
        ]
    yield from out
    for p in scene.primitives:
        yield from _primitive_lines(p)
    if scene.csg:
        yield "CSG"
        for c in scene.csg:
            yield f"{c.left} {c.left_class} {c.right} {c.right_class} {c.op} {c.result}"
    yield "END"


#: Lines encoded and written at a time by :func:`write`.
WRITE_LINES = 4096


def write(scene: Scene, path: str | Path, header: str | None = None) -> None:
    """Write ``scene`` as canonical ``.RT`` text to ``path`` (atomically), :data:`WRITE_LINES`
    lines at a time: the text of a 100 000-primitive scene is never held whole."""
    from csgcheck.scenes.images import atomic_output

    lines = _lines(scene, header)
    with atomic_output(Path(path)) as f:
        while batch := list(itertools.islice(lines, WRITE_LINES)):
            f.write("".join(line + "\n" for line in batch).encode("ascii"))
