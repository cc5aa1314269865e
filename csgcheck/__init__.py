"""csgcheck as a library: check a CSG scene against your renderer from Python, in your own
tests (``pytest``: the ``csgcheck`` fixture of :mod:`csgcheck.pytest_plugin`).

>>> import csgcheck
>>> result = csgcheck.check("goruntu2", renderers="pov", size="64x40")  # doctest: +SKIP
>>> result                                                              # doctest: +SKIP
<Check goruntu2 at 64x40: explained, 1 flag(s) (0 unexplained, 0 undecided), 0 failed renderer(s); ref against pov>
>>> result.assert_clean()                                               # doctest: +SKIP

``renderers`` is a list or one renderer (a string is one name, never its letters); ``size`` is
``(width, height)`` or ``"WxH"``, each side at least 11 (SSIM's window). A renderer is a
built-in one's name (``pov``, ``scad``, ``mesh``), the name of one declared in
a ``csgcheck.toml`` (``config=``), a declaration string as ``--renderer`` takes it, or a
renderer object (:class:`csgcheck.harness.renderers.Renderer`). The judge is the one ``csgcheck
compare`` and ``csgcheck report`` run: the same flags, verdicts and diagnoses.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

__all__ = ["Check", "CheckError", "check", "renderers"]

if TYPE_CHECKING:
    from ._api import Check, CheckError, check, renderers


def __getattr__(name: str):
    """The API from :mod:`._api` on first use (PEP 562): ``import csgcheck`` alone, which every
    ``python -m csgcheck`` and every import of a submodule does first, then costs nothing of the
    judge's imports (scipy, matplotlib: about 1 CPU-second a process)."""
    if name in __all__:
        from . import _api

        return getattr(_api, name)
    raise AttributeError(f"module 'csgcheck' has no attribute {name!r}")
