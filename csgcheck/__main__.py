"""``python -m csgcheck`` is the ``csgcheck`` command."""

from csgcheck.harness.cli import console

console()
