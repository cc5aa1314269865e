"""One module per ``csgcheck`` subcommand; each has ``add_parser(subparsers)``."""

from . import scenes_cmd, validate

COMMANDS = (validate, scenes_cmd)
