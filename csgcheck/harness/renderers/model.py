"""A renderer's model: which of the thesis's shading terms it renders, declared by the
renderer and compared like for like.

No renderer but the reference models the thesis's shading exactly (thesis §3: ambient,
Lambert diffuse, a specular term cut at N.H <= 0.6, shadow feelers, mirror reflection
weighted by REFLWGT, the local colour weighted by LOCLWGT, lamps drawn as spheres). A
renderer that leaves a term out would differ from the reference over most of every
picture, and that one region would hide its real bugs. So every renderer declares what it
models (:class:`RendererModel`): the built-in ones in their adapters, a user's under
``[renderers.NAME.model]`` in ``csgcheck.toml`` or with ``--model NAME:KEY=VALUE,...``.
The reference has every term, so it renders any model exactly (:meth:`RendererModel.apply`:
a term left out is a scene whose ``.RT`` values leave it out, or a kernel switch), and the
harness compares the renderer with the reference's render of the renderer's own model.

An honest declaration of a correct renderer gives no flag; a declaration is never
guessed or applied silently (``csgcheck suggest`` measures which model a renderer's
pictures match best and prints it for the user to copy).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum

from csgcheck.scenes import Scene
from csgcheck.scenes.model import Material
from csgcheck.scenes.request import MAX_SAMPLES, RenderRequest, Specular, Term
from csgcheck.scenes.rt_reader import quote


class SpecularModel(StrEnum):
    """The specular term a renderer computes: the thesis's Blinn term cut at N.H <= 0.6
    (thesis §3.3), plain Blinn (what POV-Ray computes: povray.md), or none."""

    THESIS = "thesis"
    BLINN = "blinn"
    NONE = "none"


class ModelError(ValueError):
    """A model declaration with an unknown key or a value of the wrong type or range."""


@dataclass(frozen=True)
class Key:
    """One key of a model declaration: its type and what it means (for errors and docs)."""

    kind: str
    meaning: str


#: The keys of a declaration, in the order the README's table lists them.
KEYS: dict[str, Key] = {
    "shadows": Key("bool", "shadow feelers towards each lamp (false: every lamp lights every surface facing it)"),
    "specular": Key("thesis|blinn|none", "the specular term: cut at N.H <= 0.6, plain Blinn, or none"),
    "reflection": Key("int >= 0", "most mirror reflections a ray follows (0 none); default as the scene's RDEPTH"),
    "local_weight": Key("bool", "LOCLWGT multiplies the local colour (false: weight 1)"),
    "lamps_visible": Key("bool", "lamps are drawn as spheres of their INTENS (false: not drawn; they still light)"),
    "ambient": Key("bool", "the ambient term AMBIENT * AMBRFL"),
    "checker": Key("bool", "CHECKER textures (false: a CHECKER material is drawn as DUZ, tile white)"),
    "samples": Key(f"int 1..{MAX_SAMPLES}", "N for N x N stratified antialiasing samples a pixel, box filter"),
    "shaded": Key("bool", "its colour is a shading of the scene (false: only its ID map is compared)"),
}


@dataclass(frozen=True)
class RendererModel:
    """What a renderer models of the thesis's picture (the defaults: all of it, as the
    reference renders it).

    Attributes
    ----------
    shadows : bool
        Shadow feelers (thesis §3.2).
    specular : SpecularModel
        Which specular term.
    reflection : int, optional
        Most mirror reflections a ray follows; None: the scene's ``RDEPTH - 1``.
    local_weight : bool
        ``LOCLWGT`` applied to the local colour (and a lamp's drawn colour).
    lamps_visible : bool
        Lamps drawn as spheres (thesis §3: a lamp is a sphere of its ``RADIUS``).
    ambient : bool
        The ambient term.
    checker : bool
        ``CHECKER`` textures.
    samples : int
        N x N antialiasing samples a pixel.
    shaded : bool
        Whether the renderer's colour is compared at all (OpenSCAD's preview colours name
        primitives; they are no shading).
    """

    shadows: bool = True
    specular: SpecularModel = SpecularModel.THESIS
    reflection: int | None = None
    local_weight: bool = True
    lamps_visible: bool = True
    ambient: bool = True
    checker: bool = True
    samples: int = 1
    shaded: bool = True

    def __post_init__(self):
        try:
            object.__setattr__(self, "specular", SpecularModel(self.specular))
        except ValueError:
            raise ModelError(f"specular {quote(str(self.specular))}, expected one of {KEYS['specular'].kind}") from None
        if self.reflection is not None and not (isinstance(self.reflection, int) and self.reflection >= 0):
            raise ModelError(f"reflection {self.reflection!r}, expected {KEYS['reflection'].kind}")
        if not (isinstance(self.samples, int) and 1 <= self.samples <= MAX_SAMPLES):
            raise ModelError(f"samples {self.samples!r}, expected {KEYS['samples'].kind}")

    # -- what the reference renders for it ---------------------------------------------

    def apply(self, scene: Scene, request: RenderRequest) -> tuple[Scene, RenderRequest]:
        """The scene and request with which the reference renders this model exactly: a
        term left out is a scene whose ``.RT`` values leave it out (SPCRFL 0, LOCLWGT 1,
        DUZ for CHECKER, a lower RDEPTH) or a kernel switch (``terms_off``), on top of what
        the request already leaves out."""
        if self == FULL:
            return scene, request
        materials = tuple(self._material(m) for m in scene.materials)
        env = scene.environment
        if not self.local_weight:
            env = dataclasses.replace(env, loclwgt=(1.0, 1.0, 1.0))
        if self.reflection is not None:
            env = dataclasses.replace(env, rdepth=min(env.rdepth, self.reflection + 1))
        scene = dataclasses.replace(scene, materials=materials, environment=env)
        off = set(request.terms_off)
        off |= {t for t, kept in ((Term.SHADOWS, self.shadows), (Term.AMBIENT, self.ambient)) if not kept}
        if not self.lamps_visible:
            off.add(Term.LAMPS)
        specular = Specular.BLINN if self.specular is SpecularModel.BLINN else request.specular
        return scene, request.replace(terms_off=frozenset(off), specular=specular, samples=self.samples)

    def _material(self, m: Material) -> Material:
        if self.specular is SpecularModel.NONE:
            m = dataclasses.replace(m, spcrfl=(0.0, 0.0, 0.0))
        if not self.checker and m.check is not None:
            m = Material(m.type, "DUZ", m.ambrfl, m.difrfl, m.spcrfl, m.gloss)
        return m

    def has(self, term: str) -> bool:
        """Whether the model renders ``term`` (a name of :func:`csgcheck.harness.judge.diagnose.term_variants`),
        so that re-rendering the reference without it can tell anything."""
        return {
            "shadows": self.shadows,
            "ambient": self.ambient,
            "reflection": self.reflection != 0,
            "checker": self.checker,
            "specular": self.specular is not SpecularModel.NONE,
            "specular cut": self.specular is SpecularModel.THESIS,
            "lamps": self.lamps_visible,
            "local weight": self.local_weight,
        }.get(term, True)

    # -- how people read and write it ---------------------------------------------------

    def left_out(self) -> list[str]:
        """What this model leaves out or changes, in words (empty for the full model)."""
        out = []
        for name in KEYS:
            value, default = getattr(self, name), getattr(FULL, name)
            if value != default:
                out.append(f"{name} = {_toml(value)}")
        return out

    def describe(self) -> str:
        """``full thesis model`` or the keys that differ from it (``shadows = false, ...``)."""
        return ", ".join(self.left_out()) or "the full thesis model"

    def to_toml(self, name: str, unknown: set[str] = frozenset()) -> str:
        """A ``[renderers.NAME.model]`` table declaring this model (every key but those of
        ``unknown``, which a comment says were not told: the default stands for them until
        the user declares them)."""
        lines = [f"[renderers.{name}.model]"]
        for key in KEYS:
            value = getattr(self, key)
            if key in unknown:
                lines.append(f"# {key} = ?   (cannot tell from these scenes; declare it yourself)")
            elif value is not None:
                lines.append(f"{key} = {_toml(value)}")
        return "\n".join(lines) + "\n"

    def to_json(self) -> dict[str, object]:
        return {k: (v.value if isinstance(v, StrEnum) else v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_mapping(cls, table: Mapping[str, object], where: Callable[[str], str] = lambda _: "") -> RendererModel:
        """A model from a TOML table or parsed CLI pairs; ``where(key)`` is the prefix of an
        error about ``key`` (``FILE:LINE:COLUMN: ``). Unknown keys, wrong types and values
        out of range raise :class:`ModelError`, one line naming the key, the value and what
        was expected."""
        values: dict[str, object] = {}
        for key, value in table.items():
            if key not in KEYS:
                raise ModelError(f"{where(key)}unknown model key {quote(key)}, expected one of {', '.join(KEYS)}")
            values[key] = _checked(key, value, where(key))
        return cls(**values)

    @classmethod
    def parse(cls, text: str) -> RendererModel:
        """The CLI form ``KEY=VALUE[,KEY=VALUE...]`` (``shadows=false,specular=none``)."""
        pairs: dict[str, object] = {}
        for item in filter(None, (t.strip() for t in text.split(","))):
            key, sep, value = item.partition("=")
            if not sep:
                raise ModelError(f"{quote(item)} is not KEY=VALUE (e.g. shadows=false,specular=none)")
            pairs[key.strip()] = _cli_value(value.strip())
        return cls.from_mapping(pairs)


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, StrEnum):
        return f'"{value.value}"'
    return str(value)


def toml_text(value: object) -> str:
    """``value`` spelled as TOML writes it, for an error about a TOML file (``false``, not
    Python's ``False``; ``"text"``; ``[1, "a"]``; ``{ k = 1 }``), cut as :func:`quote` cuts."""

    def spell(v: object) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(spell(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {spell(x)}" for k, x in v.items()) + " }"
        if isinstance(v, float) and v != v:
            return "nan"
        if isinstance(v, float) and v in (float("inf"), float("-inf")):
            return "inf" if v > 0 else "-inf"
        return str(v)

    return quote(spell(value), "")


def _cli_value(text: str) -> object:
    """A CLI value as TOML would type it: true/false, an integer, else a string."""
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        return text


def _checked(key: str, value: object, where: str) -> object:
    """``value`` of ``key`` if its type fits, else a :class:`ModelError`."""
    kind = KEYS[key].kind
    shown = quote(value) if isinstance(value, str) else toml_text(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ModelError(f"{where}{key} = {shown}: expected true or false")
        return value
    if kind.startswith("int"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ModelError(f"{where}{key} = {shown}: expected an integer ({kind})")
        low, high = (0, None) if key == "reflection" else (1, MAX_SAMPLES)
        if value < low or (high is not None and value > high):
            raise ModelError(f"{where}{key} = {shown}: out of range, expected {kind}")
        return value
    if not isinstance(value, str) or value not in [s.value for s in SpecularModel]:
        raise ModelError(f"{where}{key} = {shown}: expected one of {kind}")
    return SpecularModel(value)


#: The thesis's whole picture: what the reference renders, and a renderer that declares nothing.
FULL = RendererModel()
