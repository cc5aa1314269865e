"""One module per ``csgcheck`` subcommand; each has ``add_parser(subparsers)``.

The modules are imported when asked for (:func:`modules`): a command run imports only its own
module (``csgcheck render``, which a user's renderer contract and the self-test start hundreds
of times, then imports none of the judge's modules: 0.4 against 1.2 CPU-seconds a process).
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: Each subcommand's module, in the order ``csgcheck --help`` lists them.
MODULES = {
    "validate": "validate",
    "scenes": "scenes_cmd",
    "render": "render_cmd",
    "convert": "convert_cmd",
    "import": "import_cmd",
    "compare": "compare_cmd",
    "report": "report_cmd",
    "fuzz": "fuzz_cmd",
    "metamorphic": "metamorphic_cmd",
    "selftest": "selftest_cmd",
    "suggest": "suggest_cmd",
    "tradeoff": "study_cmds",
    "stress": "study_cmds",
}


def modules(command: str | None = None) -> list[ModuleType]:
    """The module of subcommand ``command``, or every subcommand's module (None, or a name
    that is none: the parser then lists them all and says what is wrong)."""
    names = [MODULES[command]] if command in MODULES else list(dict.fromkeys(MODULES.values()))
    return [importlib.import_module(f"{__name__}.{name}") for name in names]
