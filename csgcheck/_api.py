"""The library calls behind :mod:`csgcheck` (one comparison of one scene, and its verdict)."""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from csgcheck import scenes
from csgcheck.harness.commands.common import MAX_SIDE, SSIM_MIN_SIDE
from csgcheck.harness.errors import UsageError
from csgcheck.harness.judge.compare import Comparison, compare
from csgcheck.harness.judge.flags import Flag, Verdict
from csgcheck.harness.renderers import BUILTIN, ContractError, Renderer, declared, parse_declaration, resolve
from csgcheck.harness.report.ci import flag_line
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest

#: A renderer as :func:`check` takes it: a name, a declaration (``NAME=COMMAND...``) or an object.
RendererSpec = str | Renderer
#: A picture size as :func:`check` takes it: ``(width, height)`` or ``"WxH"``.
SizeSpec = tuple[int, int] | str
#: The pattern of a ``"WxH"`` size, as ``--size`` takes it (``csgcheck.harness.commands.common._size``).
_SIZE_TEXT = re.compile(r"\s*([0-9]+)\s*[xX]\s*([0-9]+)\s*")


class CheckError(AssertionError):
    """A scene did not pass: an unexplained flag (an undecided one with ``allow_undecided=False``)
    or a renderer that failed. The message lists each, one line per flag."""


@dataclass(frozen=True, repr=False)
class Check:
    """One scene compared with the reference: the comparison and its verdict.

    Its ``repr`` is one line (the scene, the size, the verdict and the counts of flags): the
    comparison it holds has every picture of the run, megabytes of arrays that a ``repr`` of
    the dataclass would print.

    Attributes
    ----------
    comparison : csgcheck.harness.judge.compare.Comparison
        Everything the judge found (pictures, flags, metrics).
    """

    comparison: Comparison

    def __repr__(self) -> str:
        cmp = self.comparison
        others = [r for r in cmp.renderers if r != "ref"]
        return (
            f"<Check {cmp.scene.name} at {cmp.size[0]}x{cmp.size[1]}: {self.status}, {len(cmp.flags)} flag(s) "
            f"({len(self.unexplained)} unexplained, {len(self.undecided)} undecided), "
            f"{len(self.failures)} failed renderer(s); ref against {', '.join(others)}>"
        )

    @property
    def scene(self) -> str:
        """The name of the scene compared."""
        return self.comparison.scene.name

    @property
    def size(self) -> tuple[int, int]:
        """The picture size every renderer drew, ``(width, height)``."""
        return tuple(self.comparison.size)  # type: ignore[return-value]

    @property
    def status(self) -> str:
        """The scene's verdict, the worst of its flags': ``agree``, ``explained``,
        ``undecided``, ``unexplained`` or ``renderer failed`` (README, "Verdicts")."""
        return self.comparison.status

    @property
    def flags(self) -> list[Flag]:
        """Every flag the judge raised, whatever its verdict (a copy of the list)."""
        return list(self.comparison.flags)

    @property
    def unexplained(self) -> list[Flag]:
        """The flags nothing explains: each fails :meth:`assert_clean`."""
        return [f for f in self.comparison.flags if f.verdict is Verdict.UNEXPLAINED]

    @property
    def undecided(self) -> list[Flag]:
        """The flags the reference's precision cannot decide ("cannot decide here"): they fail
        :meth:`assert_clean` with ``allow_undecided=False`` only."""
        return [f for f in self.comparison.flags if f.verdict is Verdict.UNDECIDED]

    @property
    def failures(self) -> dict[str, str]:
        """Renderers that could not run, by name, with why (their tool's message)."""
        return self.comparison.failures

    def summary(self) -> dict[str, object]:
        """The scene's JSON summary, as ``report`` writes it."""
        return self.comparison.to_json()

    def write(self, folder: str | os.PathLike | OutputFolder) -> Path:
        """The scene's report page (pictures, flags, metrics) in ``folder``; returns its path.
        A link planted at a folder or file the page is written into below ``folder`` (an
        :class:`~csgcheck.harness.report.output_dir.OutputFolder`: below its root) is refused,
        never followed."""
        from csgcheck.harness.report.pages import write_scene

        out = OutputFolder.of(folder)
        write_scene(self.comparison, out)
        return out.path / "index.html"

    def problems(self, allow_undecided: bool = True) -> list[str]:
        """One line per reason the scene does not pass (empty: it passes)."""
        cmp = self.comparison
        out = [f"{cmp.label(r)} failed: {(why.splitlines() or [''])[0]}" for r, why in self.failures.items()]
        bad = self.unexplained + ([] if allow_undecided else self.undecided)
        return out + [flag_line(f.to_json(), cmp.label(f.renderer)) for f in bad]

    def assert_clean(self, allow_undecided: bool = True, page: str | os.PathLike | None = None) -> None:
        """Raise :class:`CheckError` unless every flag is explained (or undecided, with
        ``allow_undecided``) and every renderer ran; ``page``: write the scene's page there
        when it fails, and name it in the message."""
        problems = self.problems(allow_undecided)
        if not problems:
            return
        cmp = self.comparison
        where = f"\n  page: {self.write(page)}" if page is not None else ""
        size = f"{cmp.size[0]}x{cmp.size[1]}"
        lines = "\n".join(f"  - {p}" for p in problems)
        raise CheckError(f"{cmp.scene.name} at {size}: {len(problems)} problem(s)\n{lines}{where}")


def renderers(specs: Sequence[RendererSpec] | RendererSpec, config: str | os.PathLike | None = None) -> list[Renderer]:
    """The renderers ``specs`` names, the reference first: names of built-in renderers or of
    those ``config`` (a ``csgcheck.toml``; None: ``./csgcheck.toml`` if there is one) declares,
    declarations (``NAME=COMMAND ...``, as ``--renderer`` takes them) and renderer objects.
    One name, declaration or object alone is a list of one: a string is never split into its
    letters."""
    if isinstance(specs, (str, Renderer)) or not isinstance(specs, Sequence):
        specs = [specs]  # type: ignore[list-item]
    externals = declared(config)
    names: list[str] = []
    objects: dict[str, Renderer] = {}
    for spec in specs:
        if isinstance(spec, str) and "=" in spec:
            r = parse_declaration(spec)
            externals[r.name] = r
            names.append(r.name)
        elif isinstance(spec, str):
            names.append(spec)
        else:
            objects[spec.name] = spec
            names.append(spec.name)
    chosen = resolve([n for n in names if n not in objects], externals)
    return chosen + [objects[n] for n in names if n in objects and n != "ref"]


def picture_size(size: SizeSpec, what: str = "size") -> tuple[int, int]:
    """``size`` (``(width, height)`` or ``"WxH"``) as a pair of ints, each side from
    :data:`SSIM_MIN_SIDE` to :data:`MAX_SIDE`: the judge's SSIM uses scikit-image's Gaussian
    window of 11 x 11 (``csgcheck.harness.commands.common.SSIM_MIN_SIDE``), which a smaller
    picture cannot hold (``--size`` of ``compare`` refuses it the same way).

    Raises
    ------
    ValueError
        One line naming the value and what was expected.
    """
    if isinstance(size, str):
        m = _SIZE_TEXT.fullmatch(size)
        if not m:
            raise ValueError(f"{what} {size!r}: expected (width, height) or 'WxH', e.g. (160, 100) or '160x100'")
        pair = tuple(int(g) if len(g) <= len(str(MAX_SIDE)) else MAX_SIDE + 1 for g in m.groups())
    elif isinstance(size, Sequence) and len(size) == 2 and all(_is_int(v) for v in size):
        pair = (int(size[0]), int(size[1]))
    else:
        raise ValueError(f"{what} {size!r}: expected (width, height) or 'WxH', e.g. (160, 100) or '160x100'")
    w, h = pair
    if min(w, h) < SSIM_MIN_SIDE:
        raise ValueError(
            f"{what} {w}x{h}: at least {SSIM_MIN_SIDE}x{SSIM_MIN_SIDE} for SSIM (its Gaussian window is "
            f"{SSIM_MIN_SIDE} pixels wide)"
        )
    if max(w, h) > MAX_SIDE:
        raise ValueError(f"{what} {w}x{h}: each side at most {MAX_SIDE}")
    return w, h


def _is_int(v: object) -> bool:
    """An integer (``numpy.int64`` too), not a bool or a float."""
    import numbers

    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def check(
    scene: str | os.PathLike | Scene,
    renderers: Sequence[RendererSpec] | RendererSpec = ("pov",),
    *,
    config: str | os.PathLike | None = None,
    size: SizeSpec | None = None,
    precision: str = "fp64",
) -> Check:
    """Compare ``scene`` (a ``.rt`` path, a bundled scene's name or a :class:`scenes.Scene`)
    rendered by the reference and by ``renderers`` (a list, or one name, declaration or object:
    see :func:`csgcheck.renderers`) at ``size`` (``(width, height)`` or ``"WxH"``; None: the
    scene's XRES x YRES), and judge it as ``csgcheck compare`` does.

    Raises
    ------
    scenes.SceneError
        A scene that does not read (its message names file:line:column).
    ValueError
        An unknown renderer, a declaration that breaks the contract, a size that is not one,
        or is under 11 x 11 (SSIM's window). A size of stretched pixels is compared for a
        renderer that draws square ones on a square grid (``harness.renderers.square``).
    """
    s = scene if isinstance(scene, Scene) else scenes.resolve(os.fspath(scene))
    if size is not None:
        size = picture_size(size)
    else:
        try:
            picture_size((s.resolution.xres, s.resolution.yres), f"scene {s.name}'s XRES x YRES")
        except ValueError as exc:
            raise ValueError(f"{exc}; give size=(width, height)") from None
    try:
        chosen = _resolve(renderers, config)
    except (ContractError, UsageError) as exc:
        raise ValueError(str(exc)) from None
    if not {r.name for r in chosen} - {"ref"}:
        raise ValueError(f"nothing to compare the reference with: name a renderer (built-in: {', '.join(BUILTIN[1:])})")
    return Check(compare(s, RenderRequest(size=size, precision=precision), chosen))


#: :func:`renderers` under a name that :func:`check`'s parameter ``renderers`` does not hide.
_resolve = renderers
