"""``python -m harness`` is ``csgcheck``."""

from .cli import console

console()
