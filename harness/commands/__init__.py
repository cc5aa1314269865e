"""One module per ``csgcheck`` subcommand; each has ``add_parser(subparsers)``."""

from . import convert_cmd, render_cmd, scenes_cmd, validate

COMMANDS = (validate, scenes_cmd, render_cmd, convert_cmd)
