"""One module per ``csgcheck`` subcommand; each has ``add_parser(subparsers)``."""

from csgcheck.harness.commands import (
    compare_cmd,
    convert_cmd,
    fuzz_cmd,
    import_cmd,
    metamorphic_cmd,
    render_cmd,
    report_cmd,
    scenes_cmd,
    selftest_cmd,
    study_cmds,
    suggest_cmd,
    validate,
)

COMMANDS = (
    validate,
    scenes_cmd,
    render_cmd,
    convert_cmd,
    import_cmd,
    compare_cmd,
    report_cmd,
    fuzz_cmd,
    metamorphic_cmd,
    selftest_cmd,
    suggest_cmd,
    study_cmds,
)
