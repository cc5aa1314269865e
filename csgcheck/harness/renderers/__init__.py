"""Every renderer the harness runs, behind one interface (:mod:`.interface`):
``renderer.render(scene, request) -> RenderOutput``.

==========  ==============================================  =====================
name        module                                          what it gives
==========  ==============================================  =====================
``ref``     :mod:`.reference` (the thesis algorithm, PoCL)  colour, IDs and AOVs
``pov``     :mod:`.povray` (SDL translation, ``povray``)    colour and IDs
``scad``    :mod:`.openscad` (preview under ``xvfb-run``)   colour and IDs
``mesh``    :mod:`.mesh` (manifold3d mesh, Embree)          IDs, depth, normal
``mitsuba`` :mod:`.mitsuba` (manifold3d mesh, Mitsuba 3)    colour and IDs
``occt``    :mod:`.occt` (exact B-rep, OpenCASCADE)         colour, IDs and AOVs
any other   :mod:`.external` (a user's program)             colour, IDs if written
==========  ==============================================  =====================

A user's renderers are declared in a ``csgcheck.toml`` (:func:`load_config`) or on the
command line (:func:`parse_declaration`), and are then named like the built-in ones.
Outside programs are started only by :mod:`.process`, through the renderer modules.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
import shlex
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from csgcheck.harness.renderers.errors import ContractError
from csgcheck.harness.renderers.model import FULL, ModelError, RendererModel, SpecularModel, toml_text
from csgcheck.scenes.ids import UNDECIDED
from csgcheck.scenes.rt_reader import quote

if TYPE_CHECKING:
    from csgcheck.harness.renderers.cache import RenderCache
    from csgcheck.harness.renderers.external import ColourEncoding, ExternalRenderer
    from csgcheck.harness.renderers.interface import Renderer, RenderOutput
    from csgcheck.harness.renderers.mesh import MeshCaster
    from csgcheck.harness.renderers.mitsuba import Mitsuba
    from csgcheck.harness.renderers.occt import OpenCascade
    from csgcheck.harness.renderers.openscad import OpenScad
    from csgcheck.harness.renderers.povray import PovRay
    from csgcheck.harness.renderers.reference import Reference

#: The names this package gives from its modules, imported on first use (PEP 562): a process
#: that only names or declares renderers (``csgcheck render``, the CLI's argument checks) then
#: imports no adapter, nor the judge and scipy behind them (0.6 CPU-seconds a process).
_LAZY = {
    "RenderCache": "cache",
    "ColourEncoding": "external",
    "ExternalRenderer": "external",
    "Renderer": "interface",
    "RenderOutput": "interface",
    "MeshCaster": "mesh",
    "Mitsuba": "mitsuba",
    "OpenCascade": "occt",
    "OpenScad": "openscad",
    "PovRay": "povray",
    "Reference": "reference",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The built-in renderers, the reference first.
BUILTIN = ("ref", "pov", "scad", "mesh")
#: Built-in renderers run only when named (``--renderers ...,occt,mitsuba``), not in the
#: default set :data:`BUILTIN`: the second witnesses, each an optional extra
#: (``csgcheck[occt]``, ``csgcheck[mitsuba]``).
OPTIONAL = ("occt", "mitsuba")
#: The file the commands read renderer declarations from when it is in the current folder.
CONFIG_NAME = "csgcheck.toml"
#: Keys of a ``[renderers.NAME]`` table.
CONFIG_KEYS = {"command": list, "colour": str, "label": str, "timeout": (int, float), "model": dict, "lineage": list}
#: What each key of :data:`CONFIG_KEYS` takes, as TOML spells it (for an error).
_KIND = {
    "command": 'an array of strings, e.g. ["./mine", "{scene}", "{out}"]',
    "colour": '"linear" or "srgb"',
    "label": "a string",
    "timeout": "a number of seconds",
    "model": "a table, [renderers.NAME.model]",
    "lineage": 'an array of strings, what it shares with other renderers, e.g. ["manifold-mesh"]',
}

__all__ = [
    "BUILTIN",
    "OPTIONAL",
    "UNDECIDED",
    "ColourEncoding",
    "ContractError",
    "ExternalRenderer",
    "FULL",
    "ModelError",
    "RendererModel",
    "SpecularModel",
    "MeshCaster",
    "Mitsuba",
    "OpenCascade",
    "OpenScad",
    "PovRay",
    "Reference",
    "RenderCache",
    "RenderOutput",
    "Renderer",
    "builtin",
    "load_config",
    "parse_declaration",
    "parse_model",
    "resolve",
]


def builtin(name: str, max_memory: int | None = None, device: str | None = None) -> Renderer:
    """The built-in renderer ``name`` (``max_memory`` and ``device`` are the reference's)."""
    if name == "ref":
        return __getattr__("Reference")(device, max_memory)
    makers = {"pov": "PovRay", "scad": "OpenScad", "mesh": "MeshCaster", "occt": "OpenCascade", "mitsuba": "Mitsuba"}
    if name not in makers:
        raise ContractError(f"unknown renderer '{name}', expected one of {', '.join(BUILTIN + OPTIONAL)}")
    return __getattr__(makers[name])()


def parse_declaration(text: str) -> ExternalRenderer:
    """``--renderer NAME[:ENCODING]=TEMPLATE``: TEMPLATE split like a shell splits words
    (``shlex``; nothing is run through a shell), ENCODING ``srgb`` (default) or ``linear``."""
    m = re.fullmatch(r"\s*([^=:\s]+)(?::(\w+))?\s*=(.*)", text, re.S)
    if not m:
        raise ContractError(f"{quote(text)} is not NAME=COMMAND (e.g. mine='my-renderer {{scene}} {{out}}')")
    name, encoding, template = m.groups()
    try:
        argv = tuple(shlex.split(template))
    except ValueError as exc:
        raise ContractError(f"renderer {quote(name, '')}: cannot split the command ({exc})") from None
    from csgcheck.harness.renderers.external import ColourEncoding, ExternalRenderer

    return ExternalRenderer(name, argv, encoding or ColourEncoding.SRGB, folder=str(Path.cwd()))


def _header(lines: list[str], path: tuple[str, ...]) -> int | None:
    """Index in ``lines`` of the TOML table header ``[a.b.c]`` of ``path``, or None."""
    parts = r"\s*\.\s*".join(rf"\"?{re.escape(p)}\"?" for p in path)
    pattern = rf"\s*\[\s*{parts}\s*\]\s*(#.*)?"
    return next((k for k, line in enumerate(lines) if re.fullmatch(pattern, line)), None)


def _key_in(lines: list[str], start: int, key: str) -> tuple[int, int] | None:
    """(line index, column) of ``key =`` in the table whose header is line ``start``."""
    for k in range(start + 1, len(lines)):
        if lines[k].lstrip().startswith("["):
            break
        m = re.match(rf"(\s*)\"?{re.escape(key)}\"?\s*=", lines[k])
        if m:
            return k, len(m.group(1)) + 1
    return None


def _where(path: Path, text: str, name: str, key: str | None = None, sub: str | None = None) -> str:
    """``FILE:LINE:COLUMN`` of ``key`` in ``[renderers.NAME]`` (or of ``key`` in its ``sub``
    table: a ``[renderers.NAME.SUB]`` table or an inline ``SUB = {...}``); the nearest header
    when the key is not found."""
    lines = text.splitlines()
    table = _header(lines, ("renderers", name))
    if sub is not None:
        own = _header(lines, ("renderers", name, sub))
        if own is not None:
            at = _key_in(lines, own, key) if key else None
            return f"{path}:{at[0] + 1}:{at[1]}" if at else f"{path}:{own + 1}:1"
        at = _key_in(lines, table, sub) if table is not None else None
        if at is not None:  # an inline table: the key's column on its line
            col = lines[at[0]].find(key, at[1]) if key else -1
            return f"{path}:{at[0] + 1}:{col + 1 if col >= 0 else at[1]}"
    if table is None:
        return f"{path}:1:1"
    at = _key_in(lines, table, key) if key else None
    return f"{path}:{at[0] + 1}:{at[1]}" if at else f"{path}:{table + 1}:1"


def load_config(path: str | Path) -> dict[str, ExternalRenderer]:
    """The renderers declared in the TOML file ``path``: one ``[renderers.NAME]`` table each,
    with ``command`` (a list of strings with placeholders), and optionally ``colour``
    (``srgb`` or ``linear``), ``label``, ``timeout`` (seconds), ``lineage`` (what it shares
    with other renderers, ``interface.Renderer``) and a ``[renderers.NAME.model]``
    table (:class:`~.model.RendererModel`: what it models). Each command runs in the file's
    folder, so its relative paths are the file's.

    Raises :class:`ContractError` as ``FILE:LINE:COLUMN: message``.
    """
    from csgcheck.harness.renderers.external import ExternalRenderer

    path = Path(path)
    try:
        text = path.read_text()
        data = tomllib.loads(text)
    except OSError as exc:
        raise ContractError(f"{path}: cannot read it ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ContractError(f"{path}:1:1: not UTF-8 text ({exc.reason})") from None
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        where = f"{m.group(1)}:{m.group(2)}" if m else "1:1"
        raise ContractError(f"{path}:{where}: {str(exc).split(' (at ')[0]}") from None
    except RecursionError:
        raise ContractError(f"{path}:1:1: nested too deeply to read (arrays or tables inside each other)") from None
    except ValueError as exc:  # an integer of over 4300 digits (Python's int conversion limit)
        raise ContractError(f"{path}:1:1: {quote(str(exc))}: expected numbers of at most 4300 digits") from None
    unknown = sorted(set(data) - {"renderers"})
    if unknown:
        raise ContractError(f"{path}:1:1: unknown table [{quote(unknown[0], '')}], expected [renderers.NAME]")
    tables = data.get("renderers", {})
    if not isinstance(tables, dict):
        line = next((k for k, t in enumerate(text.splitlines()) if re.match(r"\s*renderers\s*=", t)), 0)
        raise ContractError(f"{path}:{line + 1}:1: renderers = {toml_text(tables)}: expected [renderers.NAME] tables")
    out = {}
    for name, table in tables.items():
        where, label = _where(path, text, name), quote(name, "")
        if not isinstance(table, dict):
            raise ContractError(f"{where}: renderers.{label} is not a table")
        for key, value in table.items():
            at = _where(path, text, name, key)
            if key not in CONFIG_KEYS:
                raise ContractError(
                    f"{at}: unknown key {quote(key)} in [renderers.{label}], expected {', '.join(CONFIG_KEYS)}"
                )
            if not isinstance(value, CONFIG_KEYS[key]) or isinstance(value, bool):
                raise ContractError(
                    f"{at}: {key} = {toml_text(value)} has the wrong type in [renderers.{label}], expected {_KIND[key]}"
                )
        command = table.get("command")
        if not command or not all(isinstance(a, str) for a in command):
            at = _where(path, text, name, "command")
            raise ContractError(f'{at}: [renderers.{label}] needs command = ["program", "{{scene}}", ...]')
        try:
            declared_model = RendererModel.from_mapping(
                table.get("model", {}), lambda key, n=name: f"{_where(path, text, n, key, 'model')}: "
            )
        except ModelError as exc:
            raise ContractError(f"{exc} (in [renderers.{label}.model])") from None
        try:
            out[name] = ExternalRenderer(
                name,
                tuple(command),
                table.get("colour", "srgb"),
                table.get("label", ""),
                table.get("timeout"),
                declared_model,
                str(path.absolute().parent),
                frozenset(table.get("lineage", ())),
            )
        except ContractError as exc:
            raise ContractError(f"{where}: {exc}") from None
    return out


def parse_model(text: str) -> tuple[str, RendererModel]:
    """``--model NAME:KEY=VALUE[,KEY=VALUE...]``: renderer NAME's model (:class:`RendererModel`)."""
    name, sep, pairs = text.partition(":")
    if not sep or not name.strip():
        raise ContractError(f"{quote(text)} is not NAME:KEY=VALUE,... (e.g. mine:shadows=false,specular=none)")
    try:
        return name.strip(), RendererModel.parse(pairs)
    except ModelError as exc:
        raise ContractError(f"--model {name.strip()}: {exc}") from None


class Declared(dict):
    """The user's renderers by name (:func:`declared`), and where they were looked for: an
    unknown name's error says which file was read, or that none was found where (a newcomer
    running ``--renderers ref,mine`` outside the folder of its ``csgcheck.toml``).

    Attributes
    ----------
    config : Path, optional
        The ``csgcheck.toml`` read (None: none was).
    looked : Path
        Where it was looked for.
    """

    def __init__(self, items=(), config: Path | None = None, looked: Path | None = None):
        super().__init__(items)
        self.config = config
        self.looked = looked if looked is not None else Path(CONFIG_NAME).absolute()


def declared(config: str | Path | None, declarations: Iterable[str] = (), models: Iterable[str] = ()) -> Declared:
    """The user's renderers: those of ``config`` (None: ``./csgcheck.toml`` if there is one),
    then each ``--renderer`` declaration (a later one of the same name wins), then each
    ``--model NAME:...`` (it replaces the model of renderer NAME)."""
    path = Path(config) if config is not None else Path(CONFIG_NAME)
    found = config is not None or path.is_file()
    out = Declared(load_config(path) if found else {}, path.absolute() if found else None, path.absolute())
    for text in declarations:
        r = parse_declaration(text)
        out[r.name] = r
    for name in out:
        if name in BUILTIN or name in OPTIONAL:
            raise ContractError(f"renderer name {quote(name)} is a built-in renderer's; choose another")
    for text in models:
        name, m = parse_model(text)
        if name not in out:
            known = ", ".join(out) or "none"
            raise ContractError(
                f"--model {quote(name, '')}: no renderer of your own is called {quote(name)} (declared: {known})"
            )
        out[name] = dataclasses.replace(out[name], model=m)
    return out


def resolve(
    names: Sequence[str],
    externals: Mapping[str, ExternalRenderer] | None = None,
    max_memory: int | None = None,
    device: str | None = None,
) -> list[Renderer]:
    """The renderers called ``names``, the reference first (added when missing)."""
    externals = externals if externals is not None else {}
    out: list[Renderer] = [builtin("ref", max_memory, device)]
    for name in dict.fromkeys(names):
        if name == "ref":
            continue
        if name in externals:
            out.append(externals[name])
        elif name in BUILTIN or name in OPTIONAL:
            out.append(builtin(name))
        else:
            known = [*BUILTIN, *OPTIONAL, *externals]
            raise ContractError(
                f"unknown renderer '{name}', expected some of {','.join(known)}{_where_declared(name, externals)}"
            )
    return out


def _where_declared(name: str, externals: Mapping[str, ExternalRenderer]) -> str:
    """What an unknown renderer's error adds: the config that was read and what it declares,
    or that none was found where it was looked for, and how to declare ``name``."""
    config, looked = getattr(externals, "config", None), getattr(externals, "looked", None)
    if config is not None:
        return f"; {config} declares {', '.join(n for n in externals if n not in BUILTIN) or 'none'}"
    if looked is None:
        return ""
    return (
        f"; no {CONFIG_NAME} was found ({looked} does not exist): declare it there as [renderers.{name}] with "
        f"command = [...], name another file with --config FILE, or give --renderer '{name}=COMMAND'"
    )
