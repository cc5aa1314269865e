"""Strict reader of the thesis's ``.RT`` scene format (thesis.md §5).

The format: blocks opened by a keyword alone on a line (``RESOLUTION``,
``SPHERE``, ...), ``KEY = value ...`` lines inside them, the ``CSG`` block's
lines ``NAME1 CLASS1 NAME2 CLASS2 OP NAME3``, and ``END`` closing the file.
Project extensions: ``#`` starts a comment to the end of the line (repaired
files say what was repaired), and the ``PLANE`` and ``POLYGON`` blocks of thesis
chapter 2. Blocks may come in any order; the thesis's order is the canonical
one the writer uses.

The file is ASCII text of ``\\n`` (or ``\\r\\n``) lines: any other control
character than a tab, and any non-ASCII character, is refused where it stands.

Every problem raises :class:`~csgcheck.scenes.errors.SceneError` naming
``file:line:column``, the key, the value found and what was expected. Nothing
else escapes :func:`read_text`. Values are quoted in messages by :func:`quote`,
which cuts long ones.
"""

from __future__ import annotations

import itertools
import math
import re
import stat
import unicodedata
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from csgcheck.scenes.errors import SceneError
from csgcheck.scenes.model import (
    AmbientLight,
    Box,
    Checker,
    Cone,
    CsgLine,
    Cylinder,
    Environment,
    Ground,
    Lamp,
    Material,
    Observer,
    Plane,
    Polygon,
    Resolution,
    Scene,
    Sphere,
)

#: Largest pixel count along either axis.
MAX_RESOLUTION = 16384
#: Largest .RT file read (bytes): about 200 times the largest scene written here (a
#: 4096-primitive flat union is 0.3 MiB); a larger one is refused unread.
MAX_FILE_BYTES = 64 << 20
#: Largest RDEPTH (primary ray plus RDEPTH - 1 bounces).
MAX_RDEPTH = 16
#: Largest magnitude of any number in a scene; keeps every product finite.
MAX_MAGNITUDE = 1e18
#: A box is degenerate when |det(V1, V2, V3)| < this * |V1| |V2| |V3|.
BOX_DEGENERACY = 1e-9
#: A polygon is non-planar when a vertex is further than this * its size from its plane.
POLYGON_PLANARITY = 1e-9
#: Most vertices in one POLYGON.
MAX_POLYGON_VERTICES = 1024

#: Longest value quoted whole in an error message; longer ones are cut to this many characters.
QUOTE_LENGTH = 40
#: Longest list of names (materials) in an error message, in characters.
LIST_LENGTH = 100
#: Most words on one line (no line of the format has more than six).
MAX_WORDS = 64

# Possessive quantifiers: no backtracking, linear time on a long run of digits.
_NUMBER = re.compile(r"[+-]?+(?:\d++(?:\.\d*+)?+|\.\d++)(?:[eE][+-]?+\d++)?+\Z", re.ASCII)
_INTEGER = re.compile(r"[+-]?+\d++\Z", re.ASCII)
_TOKEN = re.compile(r"[^\s=#]+|=", re.ASCII)
#: A character other than printable ASCII, tab, line feed and carriage return.
_FORBIDDEN = re.compile(r"[^\t\n\r\x20-\x7e]")
#: A carriage return not before a line feed (searched apart: one pattern of both is 2.5 times slower).
_BARE_CR = re.compile(r"\r(?!\n)")
#: Names of the control characters (unicodedata has none for them).
_CONTROL_NAMES = {
    0x00: "NULL",
    0x08: "BACKSPACE",
    0x0B: "LINE TABULATION",
    0x0C: "FORM FEED",
    0x0D: "CARRIAGE RETURN",
    0x1B: "ESCAPE",
    0x1C: "FILE SEPARATOR",
    0x1D: "GROUP SEPARATOR",
    0x1E: "RECORD SEPARATOR",
    0x1F: "UNIT SEPARATOR",
    0x7F: "DELETE",
    0x85: "NEXT LINE",
}

HEADER_BLOCKS = ("RESOLUTION", "ENVIRONMENT", "OBSERVER", "AMBIENTLIGHT")
PRIMITIVE_BLOCKS = ("GROUND", "SPHERE", "BOX", "CONE", "CYLINDER", "PLANE", "POLYGON")
BLOCKS = (*HEADER_BLOCKS, "MATERIAL", "CHECK", "LAMP", *PRIMITIVE_BLOCKS, "CSG")
SINGLE_BLOCKS = (*HEADER_BLOCKS, "GROUND", "CSG")


def quote(text: str, marks: str = "'") -> str:
    """A value for an error message: in ``marks``, cut after :data:`QUOTE_LENGTH` characters.

    Parameters
    ----------
    text : str
        The value (a token, or tokens joined by spaces).
    marks : str
        What to put around it: a single quote, or ``""`` for a name in running text.

    Returns
    -------
    str
        ``'text'``, or for a long one its start, ``...`` and its length.

    Examples
    --------
    >>> quote("P1")
    "'P1'"
    >>> quote("9" * 50)
    "'9999999999999999999999999999999999999999...' (50 characters)"
    """
    count = len(text)
    if count > QUOTE_LENGTH:
        text = text[:QUOTE_LENGTH]
    # a line break or control character inside would break the one-line message: escaped
    text = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)
    if count <= QUOTE_LENGTH:
        return f"{marks}{text}{marks}"
    return f"{marks}{text}...{marks} ({count} characters)"


def listing(names: list[str]) -> str:
    """Names for an error message, comma-separated, cut to about :data:`LIST_LENGTH` characters.

    Examples
    --------
    >>> listing(["A1", "A2"])
    'A1, A2'
    >>> listing([f"M{i}" for i in range(100)])[-26:]
    'M20, M21, ... (100 in all)'
    """
    shown: list[str] = []
    length = 0
    for name in names:
        item = quote(name, "")
        if shown and length + len(item) > LIST_LENGTH:
            return f"{', '.join(shown)}, ... ({len(names)} in all)"
        shown.append(item)
        length += len(item) + 2
    return ", ".join(shown)


def _character(char: str) -> str:
    """``U+XXXX (NAME)`` for a character in a message."""
    name = _CONTROL_NAMES.get(ord(char)) or unicodedata.name(char, "")
    if not name and unicodedata.category(char) == "Cc":
        name = "a control character"
    return f"U+{ord(char):04X} ({name})" if name else f"U+{ord(char):04X}"


@dataclass(slots=True)
class Token:
    """One word of the file with its 1-based position."""

    text: str
    line: int
    column: int


@dataclass
class Entry:
    """A ``KEY = values`` line."""

    key: Token
    values: list[Token]


@dataclass
class Block:
    """A block: its keyword token, its entries, and for ``CSG`` its rows."""

    name: Token
    entries: list[Entry] = field(default_factory=list)
    rows: list[list[Token]] = field(default_factory=list)


class _Reader:
    """Holds the file name so every error can name it."""

    def __init__(self, path: str):
        self.path = path

    def error(self, token: Token, message: str) -> SceneError:
        return SceneError(message, self.path, token.line, token.column)

    # ---------------------------------------------------------------- lexing
    def decode(self, data: bytes | str) -> str:
        """The text, checked to be ASCII with ``\\n`` or ``\\r\\n`` line ends.

        Bytes that are not UTF-8 are decoded as lone surrogates (``surrogateescape``) so that
        the first offending character, byte or not, is the one reported.
        """
        from_bytes = not isinstance(data, str)
        text = data.decode("utf-8", "surrogateescape") if from_bytes else data
        bare_cr = _BARE_CR.search(text) if "\r" in text else None
        found = [m.start() for m in (_FORBIDDEN.search(text), bare_cr) if m is not None]
        if found:
            raise self._bad_character(text, min(found), from_bytes)
        return text

    def _bad_character(self, text: str, at: int, from_bytes: bool) -> SceneError:
        line = text.count("\n", 0, at) + 1
        column = at - (text.rfind("\n", 0, at) + 1) + 1
        char = text[at]
        if from_bytes and "\udc80" <= char <= "\udcff":
            message = f"byte 0x{ord(char) - 0xDC00:02x} is not UTF-8 text, expected an ASCII .RT file"
        elif char == "\r":
            message = f"character {_character(char)} not before a line feed, expected lines ending in LF or CR LF"
        else:
            message = f"character {_character(char)} is not allowed, expected printable ASCII"
        return SceneError(message, self.path, line, column)

    def tokens(self, text: str) -> Iterator[list[Token]]:
        """Per non-blank line, its tokens (comments dropped), one line at a time.

        Lines end at ``\\n`` only (a ``\\r`` before it, checked by :meth:`decode`, is dropped);
        ``str.splitlines`` would also break at U+2028, form feeds and more, and miscount lines.
        A line of more than :data:`MAX_WORDS` words is refused at the first word too many,
        before the rest is split (a 1 MB line of ``=`` would be a million tokens).
        """
        for number, line in enumerate(text.split("\n"), 1):
            line = line.removesuffix("\r").split("#", 1)[0]
            matches = itertools.islice(_TOKEN.finditer(line), MAX_WORDS + 1)
            found = [Token(m.group(), number, m.start() + 1) for m in matches]
            if len(found) > MAX_WORDS:
                raise self.error(
                    found[-1], f"found more than {MAX_WORDS} words on one line, expected KEY = VALUE or a CSG line"
                )
            if found:
                yield found

    # --------------------------------------------------------------- blocks
    def blocks(self, lines: Iterable[list[Token]]) -> tuple[list[Block], Token]:
        blocks: list[Block] = []
        end_seen: Token | None = None
        last = Token("", 1, 1)
        for toks in lines:
            first, last = toks[0], toks[-1]
            if end_seen is not None:
                raise self.error(first, f"found {quote(first.text)} after END, expected nothing")
            if len(toks) == 1 and first.text == "END":
                end_seen = first
                continue
            if len(toks) == 1 and first.text in BLOCKS:
                blocks.append(Block(first))
                continue
            if not blocks:
                raise self.error(first, f"found {quote(first.text)}, expected a block keyword such as RESOLUTION")
            block = blocks[-1]
            if block.name.text == "CSG":
                block.rows.append(toks)
                continue
            if len(toks) == 1 and first.text.isalpha() and first.text.isupper():
                blocks_named = ", ".join(BLOCKS)
                raise self.error(first, f"unknown block {quote(first.text)}, expected one of {blocks_named} or END")
            if len(toks) < 2 or toks[1].text != "=":
                raise self.error(first, f"found {quote(' '.join(t.text for t in toks))}, expected KEY = VALUE")
            if first.text == "=":
                raise self.error(first, "found '=' with no key, expected KEY = VALUE")
            for tok in toks[2:]:
                if tok.text == "=":
                    raise self.error(tok, f"{quote(first.text, '')}: found a second '=', expected values")
            block.entries.append(Entry(first, toks[2:]))
        if end_seen is None:
            raise self.error(last, "file ends without END, expected END as its last line")
        return blocks, end_seen

    # ----------------------------------------------------------- the values
    def number(self, tok: Token, key: str) -> float:
        """A decimal number (``float`` takes any number of digits; it is the magnitude that is checked)."""
        if not _NUMBER.match(tok.text):
            raise self.error(tok, f"{key}: found {quote(tok.text)}, expected a decimal number")
        value = float(tok.text)
        if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
            raise self.error(
                tok, f"{key}: found {quote(tok.text)}, expected a finite number of magnitude <= {MAX_MAGNITUDE:g}"
            )
        return value

    def integer(self, tok: Token, key: str, low: int, high: int) -> int:
        """An integer in [low, high]; one with more digits than the bounds is out of range unparsed.

        ``int`` refuses strings of more than 4300 digits (leading zeros included) with a
        ``ValueError``, so the digits are counted first.
        """
        if not _INTEGER.match(tok.text):
            raise self.error(tok, f"{key}: found {quote(tok.text)}, expected an integer")
        sign = "-" if tok.text.startswith("-") else ""
        digits = tok.text.lstrip("+-").lstrip("0") or "0"
        if len(digits) > len(str(max(-low, high))) or not low <= int(sign + digits) <= high:
            raise self.error(tok, f"{key}: found {quote(tok.text)}, expected an integer in [{low}, {high}]")
        return int(sign + digits)


# A key's spec: how many values, how to read each, whether it is required and its default.
Conv = Callable[[_Reader, Token, str], Any]


def _num(check: Callable[[float], bool] | None = None, expected: str = "") -> Conv:
    def conv(r: _Reader, tok: Token, key: str) -> float:
        value = r.number(tok, key)
        if check is not None and not check(value):
            raise r.error(tok, f"{key}: found {quote(tok.text)}, expected {expected}")
        return value

    return conv


def _int(low: int, high: int) -> Conv:
    return lambda r, tok, key: r.integer(tok, key, low, high)


def _word(choices: tuple[str, ...] | None = None) -> Conv:
    def conv(r: _Reader, tok: Token, key: str) -> str:
        if choices is not None and tok.text not in choices:
            raise r.error(tok, f"{key}: found {quote(tok.text)}, expected one of {', '.join(choices)}")
        return tok.text

    return conv


ANY = _num()
POSITIVE = _num(lambda v: v > 0, "a positive number")
NONNEG = _num(lambda v: v >= 0, "a non-negative number")
FRACTION = _num(lambda v: 0 <= v <= 1, "a number in [0, 1]")
TILT = _num(lambda v: -90 < v < 90, "an angle strictly between -90 and 90 degrees")
OPTIONAL_ID = ("ID", 1, _int(-(2**31), 2**31 - 1), False, None)


@dataclass(frozen=True)
class KeySpec:
    """``count`` values each read by ``conv``; ``required`` or else ``default``."""

    count: int
    conv: Conv
    required: bool = True
    default: Any = None
    repeated: bool = False


def _spec(*rows: tuple) -> dict[str, KeySpec]:
    return {row[0]: KeySpec(*row[1:]) for row in rows}


_SOLID_TAIL = (("MATL", 1, _word()), ("NAME", 1, _word()), OPTIONAL_ID)
SPECS: dict[str, dict[str, KeySpec]] = {
    "RESOLUTION": _spec(
        ("OUTFILE", 1, _word(), False, None),
        ("XRES", 1, _int(1, MAX_RESOLUTION)),
        ("YRES", 1, _int(1, MAX_RESOLUTION)),
        ("XPITCH", 1, POSITIVE, False, 1.0),
        ("YPITCH", 1, POSITIVE, False, 1.0),
        ("XRANGE", 2, FRACTION, False, (0.0, 1.0)),
        ("YRANGE", 2, FRACTION, False, (0.0, 1.0)),
    ),
    "ENVIRONMENT": _spec(
        ("LOCLWGT", 3, NONNEG),
        ("REFLWGT", 3, NONNEG),
        ("MINWGT", 3, NONNEG),
        ("MAXWGT", 3, NONNEG),
        ("RDEPTH", 1, _int(1, MAX_RDEPTH)),
    ),
    "OBSERVER": _spec(("FLENGTH", 1, POSITIVE), ("OBSPOS", 3, ANY), ("ROTATE", 1, ANY), ("TILT", 1, TILT)),
    "AMBIENTLIGHT": _spec(("INTENS", 3, NONNEG)),
    "MATERIAL": _spec(
        ("TYPE", 1, _word()),
        ("TEXTURE", 1, _word(("DUZ", "CHECKER"))),
        ("AMBRFL", 3, NONNEG),
        ("DIFRFL", 3, NONNEG),
        ("SPCRFL", 3, NONNEG),
        ("GLOSS", 1, NONNEG),
    ),
    "CHECK": _spec(("TILE1", 3, NONNEG), ("TILE2", 3, NONNEG), ("TILE", 1, POSITIVE)),
    "LAMP": _spec(("LOC", 3, ANY), ("RADIUS", 1, POSITIVE), ("INTENS", 3, NONNEG)),
    "GROUND": _spec(*_SOLID_TAIL),
    "SPHERE": _spec(("LOC", 3, ANY), ("RADIUS", 1, POSITIVE), *_SOLID_TAIL),
    "BOX": _spec(("LOC", 3, ANY), ("V1", 3, ANY), ("V2", 3, ANY), ("V3", 3, ANY), *_SOLID_TAIL),
    "CONE": _spec(("LOC", 3, ANY), ("DIRECT", 3, ANY), ("RADIUS", 1, POSITIVE), ("HEIGHT", 1, POSITIVE), *_SOLID_TAIL),
    "PLANE": _spec(("COEF", 4, ANY), *_SOLID_TAIL),
    "POLYGON": _spec(("VERTEX", 3, ANY, True, None, True), *_SOLID_TAIL),
}
SPECS["CYLINDER"] = SPECS["CONE"]


def _values(r: _Reader, block: Block) -> tuple[dict[str, Any], dict[str, Entry]]:
    """Read a block's entries by its spec: values by lower-case key, and the entries by key."""
    spec = SPECS[block.name.text]
    values: dict[str, Any] = {}
    where: dict[str, Entry] = {}
    for entry in block.entries:
        key = entry.key.text
        if key not in spec:
            raise r.error(
                entry.key, f"unknown key {quote(key)} in {block.name.text}, expected one of {', '.join(spec)}"
            )
        ks = spec[key]
        if key in where and not ks.repeated:
            raise r.error(entry.key, f"{key}: given twice in this {block.name.text} block, expected once")
        if len(entry.values) != ks.count:
            found = " ".join(t.text for t in entry.values) or "nothing"
            noun = "value" if ks.count == 1 else "values"
            raise r.error(
                entry.values[0] if entry.values else entry.key,
                f"{key}: found {quote(found)} ({len(entry.values)} values), expected {ks.count} {noun}",
            )
        items = [ks.conv(r, tok, key) for tok in entry.values]
        value = items[0] if ks.count == 1 else tuple(items)
        if ks.repeated:
            values.setdefault(key.lower(), []).append(value)
        else:
            values[key.lower()] = value
        where[key] = entry
    for key, ks in spec.items():
        if key not in where:
            if ks.required:
                raise r.error(block.name, f"{block.name.text} block: missing required key {key}")
            values[key.lower()] = ks.default
    return values, where


def _norm3(v: tuple[float, ...]) -> float:
    return math.sqrt(sum(x * x for x in v))


def _det(a: tuple[float, ...], b: tuple[float, ...], c: tuple[float, ...]) -> float:
    return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])


def _check_block(r: _Reader, kind: str, v: dict[str, Any], where: dict[str, Entry]) -> None:
    """Checks that involve more than one value of a block."""
    if kind == "RESOLUTION":
        for key in ("XRANGE", "YRANGE"):
            a, b = v[key.lower()]
            if key in where and not a < b:
                raise r.error(where[key].values[0], f"{key}: found '{a:g} {b:g}', expected a < b (a non-empty range)")
    elif kind == "BOX":
        lengths = _norm3(v["v1"]) * _norm3(v["v2"]) * _norm3(v["v3"])
        if not abs(_det(v["v1"], v["v2"], v["v3"])) >= BOX_DEGENERACY * lengths or lengths == 0:
            raise r.error(
                where["V1"].key,
                f"BOX: V1 V2 V3 are degenerate (|det| < {BOX_DEGENERACY:g} |V1||V2||V3|), "
                "expected three independent edge vectors",
            )
    elif kind in ("CONE", "CYLINDER"):
        if _norm3(v["direct"]) == 0:
            raise r.error(where["DIRECT"].values[0], "DIRECT: found '0 0 0', expected a non-zero axis")
    elif kind == "PLANE":
        if _norm3(v["coef"][:3]) == 0:
            raise r.error(where["COEF"].values[0], "COEF: found A B C = 0 0 0, expected a non-zero normal")
    elif kind == "POLYGON":
        _check_polygon(r, v["vertex"], where["VERTEX"])


def _check_polygon(r: _Reader, vertices: list[tuple[float, float, float]], last: Entry) -> None:
    if not 3 <= len(vertices) <= MAX_POLYGON_VERTICES:
        raise r.error(last.key, f"VERTEX: found {len(vertices)} vertices, expected 3 to {MAX_POLYGON_VERTICES}")
    # Newell's normal: robust for any simple polygon.
    n = [0.0, 0.0, 0.0]
    for (x0, y0, z0), (x1, y1, z1) in zip(vertices, vertices[1:] + vertices[:1]):
        n[0] += (y0 - y1) * (z0 + z1)
        n[1] += (z0 - z1) * (x0 + x1)
        n[2] += (x0 - x1) * (y0 + y1)
    size = max(_norm3(tuple(p[k] - vertices[0][k] for k in range(3))) for p in vertices)
    area2 = _norm3(tuple(n))
    if size == 0 or area2 <= POLYGON_PLANARITY * size * size:
        raise r.error(last.key, "POLYGON: the vertices enclose no area, expected a non-degenerate polygon")
    unit = [c / area2 for c in n]
    for p in vertices:
        off = sum(unit[k] * (p[k] - vertices[0][k]) for k in range(3))
        if abs(off) > POLYGON_PLANARITY * size:
            raise r.error(last.key, f"POLYGON: a vertex lies {abs(off):g} off the polygon's plane, expected planar")


def _build_primitive(kind: str, v: dict[str, Any]):
    tail = {"matl": v["matl"], "name": v["name"], "id": v["id"]}
    if kind == "GROUND":
        return Ground(**tail)
    if kind == "SPHERE":
        return Sphere(v["loc"], v["radius"], **tail)
    if kind == "BOX":
        return Box(v["loc"], v["v1"], v["v2"], v["v3"], **tail)
    if kind == "CONE":
        return Cone(v["loc"], v["direct"], v["radius"], v["height"], **tail)
    if kind == "CYLINDER":
        return Cylinder(v["loc"], v["direct"], v["radius"], v["height"], **tail)
    if kind == "PLANE":
        return Plane(v["coef"], **tail)
    return Polygon(tuple(v["vertex"]), **tail)


@dataclass
class _Parts:
    """What the blocks have given so far, with the tokens to blame."""

    header: dict[str, Any] = field(default_factory=dict)
    materials: list[Material] = field(default_factory=list)
    material_tokens: dict[str, Token] = field(default_factory=dict)
    lamps: list[Lamp] = field(default_factory=list)
    primitives: list[Any] = field(default_factory=list)
    name_tokens: dict[str, Token] = field(default_factory=dict)
    matl_uses: list[Token] = field(default_factory=list)
    csg_rows: list[list[Token]] = field(default_factory=list)


def _assemble(r: _Reader, blocks: list[Block], end: Token) -> _Parts:
    parts = _Parts()
    seen: dict[str, Token] = {}
    pending_checker: tuple[Material, Entry] | None = None
    for block in blocks:
        kind = block.name.text
        if kind in SINGLE_BLOCKS and kind in seen:
            first = seen[kind]
            raise r.error(block.name, f"second {kind} block (first at line {first.line}), expected one")
        seen.setdefault(kind, block.name)
        if pending_checker is not None and kind != "CHECK":
            raise r.error(
                pending_checker[1].values[0],
                f"TEXTURE: CHECKER material {quote(pending_checker[0].type)} has no CHECK block after it, "
                "expected a CHECK block to follow",
            )
        if kind == "CSG":
            parts.csg_rows = block.rows
            continue
        values, where = _values(r, block)
        _check_block(r, kind, values, where)
        if kind in HEADER_BLOCKS:
            parts.header[kind] = values
        elif kind == "MATERIAL":
            pending_checker = _add_material(r, parts, values, where)
        elif kind == "CHECK":
            if not parts.materials or parts.materials[-1].texture != "CHECKER" or parts.materials[-1].check:
                raise r.error(block.name, "CHECK block not right after a CHECKER material, expected none here")
            last = parts.materials[-1]
            check = Checker(values["tile1"], values["tile2"], values["tile"])
            parts.materials[-1] = Material(
                last.type, last.texture, last.ambrfl, last.difrfl, last.spcrfl, last.gloss, check
            )
            pending_checker = None
        elif kind == "LAMP":
            parts.lamps.append(Lamp(values["loc"], values["radius"], values["intens"]))
        else:
            _add_primitive(r, parts, kind, values, where)
    if pending_checker is not None:
        raise r.error(
            pending_checker[1].values[0],
            f"TEXTURE: CHECKER material {quote(pending_checker[0].type)} has no CHECK block after it, "
            "expected a CHECK block to follow",
        )
    for kind in HEADER_BLOCKS:
        if kind not in parts.header:
            raise r.error(end, f"missing {kind} block, expected one per file")
    return parts


def _add_material(r: _Reader, parts: _Parts, v: dict[str, Any], where: dict[str, Entry]):
    name = v["type"]
    if name in parts.material_tokens:
        first = parts.material_tokens[name]
        raise r.error(
            where["TYPE"].values[0], f"TYPE: material {quote(name)} defined twice (first at line {first.line})"
        )
    parts.material_tokens[name] = where["TYPE"].values[0]
    material = Material(name, v["texture"], v["ambrfl"], v["difrfl"], v["spcrfl"], v["gloss"])
    parts.materials.append(material)
    return (material, where["TEXTURE"]) if material.texture == "CHECKER" else None


def _add_primitive(r: _Reader, parts: _Parts, kind: str, v: dict[str, Any], where: dict[str, Entry]) -> None:
    name_tok = where["NAME"].values[0]
    if v["name"] in parts.name_tokens:
        first = parts.name_tokens[v["name"]]
        raise r.error(name_tok, f"NAME: {quote(v['name'])} is already the name of a solid at line {first.line}")
    if v["name"] in ("P", "C") or v["name"] in ("+", "*", "-"):
        raise r.error(name_tok, f"NAME: found {quote(v['name'])}, expected a name that is not a CSG class or operator")
    parts.name_tokens[v["name"]] = name_tok
    parts.matl_uses.append(where["MATL"].values[0])
    parts.primitives.append(_build_primitive(kind, v))


def _csg_lines(r: _Reader, parts: _Parts) -> list[CsgLine]:
    """Check the CSG rows form a forest over defined solids (thesis §4) and return them."""
    kinds = {p.name: p.kind for p in parts.primitives}
    rows = parts.csg_rows
    complex_names: dict[str, Token] = {}
    for row in rows:
        if len(row) != 6:
            found = " ".join(t.text for t in row)
            words = "word" if len(row) == 1 else "words"
            raise r.error(
                row[0],
                f"CSG: found {quote(found)} ({len(row)} {words}), expected NAME1 CLASS1 NAME2 CLASS2 OP NAME3",
            )
        res = row[5]
        if res.text in kinds:
            raise r.error(res, f"CSG: result name {quote(res.text)} is already a primitive's name, expected a new name")
        if res.text in complex_names:
            raise r.error(
                res,
                f"CSG: result name {quote(res.text)} defined twice (first at line {complex_names[res.text].line})",
            )
        complex_names[res.text] = res
    lines: list[CsgLine] = []
    parent: dict[str, Token] = {}
    for row in rows:
        n1, c1, n2, c2, op, res = row
        if op.text not in ("+", "*", "-"):
            raise r.error(op, f"CSG: operator {quote(op.text)}, expected + (union), * (intersection) or - (difference)")
        for name, klass in ((n1, c1), (n2, c2)):
            _check_operand(r, name, klass, kinds, complex_names, parent)
            parent[name.text] = name
        lines.append(CsgLine(n1.text, c1.text, n2.text, c2.text, op.text, res.text))  # type: ignore[arg-type]
    _check_acyclic(r, lines, complex_names)
    return lines


def _check_operand(r, name: Token, klass: Token, kinds, complex_names, parent) -> None:
    if klass.text not in ("P", "C"):
        raise r.error(
            klass, f"CSG: class {quote(klass.text)} for {quote(name.text, '')}, expected P (primitive) or C (complex)"
        )
    if name.text in kinds:
        actual = "P"
        if kinds[name.text] == "POLYGON":
            raise r.error(name, f"CSG: {quote(name.text)} is a POLYGON, a surface and not a solid, expected a solid")
    elif name.text in complex_names:
        actual = "C"
    else:
        raise r.error(name, f"CSG: {quote(name.text)} is not defined, expected a primitive NAME or an earlier result")
    if klass.text != actual:
        what = "a primitive" if actual == "P" else "a complex solid"
        raise r.error(
            klass, f"CSG: class {quote(klass.text)} for {quote(name.text, '')}, but it is {what}, expected {actual}"
        )
    if name.text in parent:
        first = parent[name.text]
        raise r.error(
            name,
            f"CSG: {quote(name.text)} already used at line {first.line}, expected each solid to have one parent",
        )


def _check_acyclic(r: _Reader, lines: list[CsgLine], tokens: dict[str, Token]) -> None:
    children = {
        ln.result: [n for n, c in ((ln.left, ln.left_class), (ln.right, ln.right_class)) if c == "C"] for ln in lines
    }
    state: dict[str, int] = {}
    for start in children:
        if state.get(start) == 2:
            continue
        state[start] = 1
        stack = [(start, iter(children[start]))]
        while stack:
            node, it = stack[-1]
            child = next(it, None)
            if child is None:
                state[node] = 2
                stack.pop()
            elif state.get(child) == 1:
                raise r.error(tokens[child], f"CSG: {quote(child)} contains itself (a cycle), expected a tree")
            elif state.get(child) is None:
                state[child] = 1
                stack.append((child, iter(children[child])))


def read_text(data: bytes | str, path: str = "<string>") -> Scene:
    """Parse ``.RT`` text into a :class:`~csgcheck.scenes.model.Scene`.

    Raises
    ------
    SceneError
        For anything that is not a valid scene; nothing else is raised.
    """
    r = _Reader(path)
    blocks, end = r.blocks(r.tokens(r.decode(data)))
    parts = _assemble(r, blocks, end)
    for tok in parts.matl_uses:
        if tok.text not in parts.material_tokens:
            defined = listing(list(parts.material_tokens)) or "none"
            raise r.error(tok, f"MATL: material {quote(tok.text)} is not defined, expected one of: {defined}")
    csg = _csg_lines(r, parts)
    h = parts.header
    res, env, obs = h["RESOLUTION"], h["ENVIRONMENT"], h["OBSERVER"]
    return Scene(
        resolution=Resolution(
            res["xres"],
            res["yres"],
            res["outfile"],
            res["xpitch"],
            res["ypitch"],
            res["xrange"],
            res["yrange"],
        ),
        environment=Environment(env["loclwgt"], env["reflwgt"], env["minwgt"], env["maxwgt"], env["rdepth"]),
        observer=Observer(obs["flength"], obs["obspos"], obs["rotate"], obs["tilt"]),
        ambient=AmbientLight(h["AMBIENTLIGHT"]["intens"]),
        materials=tuple(parts.materials),
        lamps=tuple(parts.lamps),
        primitives=tuple(parts.primitives),
        csg=tuple(csg),
        name=Path(path).stem if path != "<string>" else "scene",
        path=None if path == "<string>" else path,
    )


def _read_bounded(f, limit: int) -> bytes:
    """At most ``limit`` bytes of ``f``, read a mebibyte at a time (``f.read(limit)`` would
    set aside ``limit`` bytes at once, and a file's stated size may be 0 or wrong)."""
    parts, total = [], 0
    while total < limit:
        part = f.read(min(1 << 20, limit - total))
        if not part:
            break
        parts.append(part)
        total += len(part)
    return b"".join(parts)


def read(path: str | Path) -> Scene:
    """Read a ``.RT`` file.

    Raises
    ------
    SceneError
        For an unreadable file or anything that is not a valid scene.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode
        if stat.S_ISDIR(mode):
            raise SceneError("is a directory, expected a .rt file", str(p))
        if not stat.S_ISREG(mode):
            raise SceneError("is not a regular file (a device, FIFO or socket), expected a .rt file", str(p))
        with p.open("rb") as f:
            data = _read_bounded(f, MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise SceneError(f"cannot read the file ({exc.strerror}), expected a readable .RT file", str(p)) from None
    if len(data) > MAX_FILE_BYTES:
        raise SceneError(f"is larger than {MAX_FILE_BYTES >> 20} MiB, expected a .RT scene", str(p))
    return read_text(data, str(p))


def name_positions(path: str | Path) -> dict[str, tuple[int, int]]:
    """Where each primitive of a ``.RT`` file starts: its ``NAME`` to the line and column of
    its block's keyword (``SPHERE``), 1-based. For a CI annotation on the primitive a flag names
    (``ci.annotations``): the scene model keeps no positions, so the file is read again, and
    a file that cannot be read or is no longer a valid scene gives ``{}`` (an annotation then
    names the file alone)."""
    try:
        with Path(path).open("rb") as f:
            data = _read_bounded(f, MAX_FILE_BYTES + 1)
        r = _Reader(str(path))
        blocks, _ = r.blocks(r.tokens(r.decode(data)))
    except (OSError, SceneError):
        return {}
    out: dict[str, tuple[int, int]] = {}
    for block in blocks:
        names = [e.values[0].text for e in block.entries if e.key.text == "NAME" and e.values]
        if names:
            out.setdefault(names[0], (block.name.line, block.name.column))
    return out
