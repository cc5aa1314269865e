"""csgcheck's pytest plugin: assert in your own test suite that a scene, rendered by your
renderer, has no unexplained flag.

Installed with csgcheck (the ``pytest11`` entry point ``csgcheck``), or named with
``-p csgcheck.pytest_plugin``. It gives the fixture ``csgcheck``::

    def test_my_renderer_on_the_thesis_scene(csgcheck):
        csgcheck.assert_clean("goruntu2", ["mine"], size=(160, 100))

``mine`` is a renderer declared in the ``csgcheck.toml`` of the folder pytest runs in (or
of ``--csgcheck-config FILE``, or the ini option ``csgcheck_config``). With no renderer list
(``csgcheck.assert_clean("goruntu2")``) every renderer declared there is checked: the fixture
is for a project's own renderers, so that is what a test that names none means (a built-in
renderer is checked only when named, ``["pov"]``); a project that declares none gets a
``ValueError`` saying so and where the file was looked for. A scene that fails
raises an ``AssertionError`` listing each unexplained flag; its report page (pictures, flags
outlined, metrics) is written under ``--csgcheck-pages DIR`` (default: the test's temporary
folder) and named in the message.

A stop of the pytest process while a check runs (SIGTERM, SIGHUP, Ctrl-C) ends the check as it
ends a ``csgcheck`` command: its renderers and everything they started are ended and its
temporary folders removed before the session stops (``pytest.exit``, exit code 128 + the
signal's number, as the CLI's). pytest itself leaves SIGTERM at its default, which kills the
process on the spot, with no cleanup, so the plugin holds it (and SIGHUP) for the length of
each check only (:func:`csgcheck.harness.cli.stop_signals_unwind`), outside which the user's
own tests keep pytest's ways.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from csgcheck.harness.report.output_dir import OutputFolder


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("csgcheck", "csgcheck: CSG renderers checked against the thesis's reference")
    group.addoption("--csgcheck-config", metavar="FILE", help="the csgcheck.toml that declares your renderers")
    group.addoption("--csgcheck-pages", metavar="DIR", help="where the pages of failing scenes are written")
    parser.addini("csgcheck_config", "the csgcheck.toml that declares your renderers (relative to the ini file)")


class Checker:
    """What the ``csgcheck`` fixture gives a test: :func:`csgcheck.check` with the session's
    configuration, and an assertion."""

    def __init__(self, config: str | None, pages: OutputFolder):
        self.config = config
        self.pages = pages

    def check(self, scene, renderers=None, **options):
        """:func:`csgcheck.check` with the session's ``csgcheck.toml``; ``renderers`` None:
        every renderer it declares (see the module docstring)."""
        import csgcheck
        from csgcheck.harness.cli import stop_signals_unwind
        from csgcheck.harness.errors import Terminated

        config = options.pop("config", self.config)
        if renderers is None:
            renderers = self.declared(config)
        try:
            with stop_signals_unwind():
                return csgcheck.check(scene, renderers, config=config, **options)
        except Terminated as exc:  # everything the check started has ended: stop the session, not the test
            pytest.exit(f"csgcheck: terminated ({exc.signal_name})", returncode=int(exc.code))

    @staticmethod
    def declared(config: str | None) -> list[str]:
        """The names of the renderers ``config`` (None: ``./csgcheck.toml``) declares; a
        ``ValueError`` when it declares none or is not there."""
        from csgcheck.harness.renderers import ContractError, declared

        try:
            found = declared(config)
        except ContractError as exc:
            raise ValueError(str(exc)) from None
        if not found:
            where = f"{found.config} declares none" if found.config else f"no csgcheck.toml at {found.looked}"
            raise ValueError(
                f"the csgcheck fixture checks your declared renderers when none is named, and {where}: declare "
                "one as [renderers.NAME] (or give --csgcheck-config FILE), or name renderers, e.g. ['pov']"
            )
        return list(found)

    def assert_clean(self, scene, renderers=None, allow_undecided: bool = True, **options):
        """Check ``scene`` and fail the test on an unexplained flag or a failed renderer; the
        scene's page is written when it fails. Returns the :class:`csgcheck.Check`."""
        result = self.check(scene, renderers, **options)
        name = Path(os.fspath(scene)).stem if not hasattr(scene, "name") else scene.name
        result.assert_clean(allow_undecided, page=self.pages / page_name(name))
        return result


@pytest.fixture
def csgcheck(request: pytest.FixtureRequest, tmp_path: Path) -> Checker:
    """A :class:`Checker` (see the module docstring)."""
    cfg = request.config
    config = cfg.getoption("csgcheck_config") or None
    if config is None and cfg.getini("csgcheck_config"):
        config = str(Path(str(cfg.inipath)).parent / cfg.getini("csgcheck_config"))
    pages = cfg.getoption("csgcheck_pages")
    # the user's --csgcheck-pages DIR is theirs (a link in it too); below it, csgcheck follows no link
    root = OutputFolder.of(pages) / page_name(request.node.name) if pages else OutputFolder.of(tmp_path / "csgcheck")
    return Checker(config, root)


def page_name(name: str) -> str:
    """``name`` (a test's node name, a scene's) as one folder name: a parametrized test's id
    may hold ``/`` (``test_x[a/b]``), which would reach into another folder."""
    plain = name.replace("/", "_").replace("\0", "_")
    return plain if plain not in ("", ".", "..") else f"_{plain}"
