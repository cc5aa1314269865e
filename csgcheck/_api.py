"""The library calls behind :mod:`csgcheck` (one comparison of one scene, and its verdict)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from csgcheck import scenes
from csgcheck.harness.commands.common import check_aspect
from csgcheck.harness.errors import UsageError
from csgcheck.harness.judge.compare import Comparison, compare
from csgcheck.harness.judge.flags import Flag, Verdict
from csgcheck.harness.renderers import BUILTIN, ContractError, Renderer, declared, parse_declaration, resolve
from csgcheck.harness.report.ci import flag_line
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest

#: A renderer as :func:`check` takes it: a name, a declaration (``NAME=COMMAND...``) or an object.
RendererSpec = str | Renderer


class CheckError(AssertionError):
    """A scene did not pass: an unexplained flag (an undecided one with ``allow_undecided=False``)
    or a renderer that failed. The message lists each, one line per flag."""


@dataclass
class Check:
    """One scene compared with the reference: the comparison and its verdict.

    Attributes
    ----------
    comparison : csgcheck.harness.judge.compare.Comparison
        Everything the judge found (pictures, flags, metrics).
    """

    comparison: Comparison

    @property
    def status(self) -> str:
        """``agree``, ``explained``, ``undecided``, ``unexplained`` or ``renderer failed``."""
        return self.comparison.status

    @property
    def flags(self) -> list[Flag]:
        return list(self.comparison.flags)

    @property
    def unexplained(self) -> list[Flag]:
        return [f for f in self.comparison.flags if f.verdict is Verdict.UNEXPLAINED]

    @property
    def undecided(self) -> list[Flag]:
        return [f for f in self.comparison.flags if f.verdict is Verdict.UNDECIDED]

    @property
    def failures(self) -> dict[str, str]:
        """Renderers that could not run, with why."""
        return self.comparison.failures

    def summary(self) -> dict[str, object]:
        """The scene's JSON summary, as ``report`` writes it."""
        return self.comparison.to_json()

    def write(self, folder: str | os.PathLike) -> Path:
        """The scene's report page (pictures, flags, metrics) in ``folder``; returns its path."""
        from csgcheck.harness.report.pages import write_scene

        write_scene(self.comparison, Path(folder))
        return Path(folder) / "index.html"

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


def renderers(specs: Sequence[RendererSpec], config: str | os.PathLike | None = None) -> list[Renderer]:
    """The renderers ``specs`` names, the reference first: names of built-in renderers or of
    those ``config`` (a ``csgcheck.toml``; None: ``./csgcheck.toml`` if there is one) declares,
    declarations (``NAME=COMMAND ...``, as ``--renderer`` takes them) and renderer objects."""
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


def check(
    scene: str | os.PathLike | Scene,
    renderers_: Sequence[RendererSpec] = ("pov",),
    *,
    config: str | os.PathLike | None = None,
    size: tuple[int, int] | None = None,
    precision: str = "fp64",
) -> Check:
    """Compare ``scene`` (a ``.rt`` path, a bundled scene's name or a :class:`scenes.Scene`)
    rendered by the reference and by ``renderers_`` (see :func:`renderers`) at ``size``
    (None: the scene's XRES x YRES), and judge it as ``csgcheck compare`` does.

    Raises
    ------
    scenes.SceneError
        A scene that does not read (its message names file:line:column).
    ValueError
        An unknown renderer, a declaration that breaks the contract, or a size the renderers
        cannot frame.
    """
    s = scene if isinstance(scene, Scene) else scenes.resolve(os.fspath(scene))
    try:
        chosen = renderers(renderers_, config)
        check_aspect(s, size, chosen, "size")
    except (ContractError, UsageError) as exc:
        raise ValueError(str(exc)) from None
    if not {r.name for r in chosen} - {"ref"}:
        raise ValueError(f"nothing to compare the reference with: name a renderer (built-in: {', '.join(BUILTIN[1:])})")
    return Check(compare(s, RenderRequest(size=size, precision=precision), chosen))
