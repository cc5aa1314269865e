"""csgcheck as a library: check a CSG scene against your renderer from Python, in your own
tests (``pytest``: the ``csgcheck`` fixture of :mod:`csgcheck.pytest_plugin`).

>>> import csgcheck
>>> result = csgcheck.check("goruntu2", ["pov"], size=(64, 40))      # doctest: +SKIP
>>> result.status, len(result.unexplained)                           # doctest: +SKIP
('explained', 0)
>>> result.assert_clean()                                            # doctest: +SKIP

A renderer is a built-in one's name (``pov``, ``scad``, ``mesh``), the name of one declared in
a ``csgcheck.toml`` (``config=``), a declaration string as ``--renderer`` takes it, or a
renderer object (:class:`csgcheck.harness.renderers.Renderer`). The judge is the one ``csgcheck
compare`` and ``csgcheck report`` run: the same flags, verdicts and diagnoses.
"""

from __future__ import annotations

from ._api import Check, CheckError, check, renderers

__all__ = ["Check", "CheckError", "check", "renderers"]
