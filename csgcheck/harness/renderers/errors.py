"""The renderers' own error of a user's mistake, apart from the adapters, so that what only
declares or names renderers (the CLI's argument checks, ``harness/errors.py``) imports none
of them."""

from __future__ import annotations


class ContractError(ValueError):
    """A renderer declaration that breaks the contract (a bad name, template or encoding)."""
