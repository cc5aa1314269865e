"""One module per ``csgcheck`` subcommand; each has ``add_parser(subparsers)``."""

from . import render_cmd, scenes_cmd, validate

COMMANDS = (validate, scenes_cmd, render_cmd)
