"""Errors the CLI reports on one line with exit code 2."""


class UsageError(Exception):
    """A wrong argument or a missing tool: the message says what to do."""
