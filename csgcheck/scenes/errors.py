"""The one error a user's scene file can cause."""

from __future__ import annotations


class SceneError(ValueError):
    """A scene file that is not valid ``.RT``.

    Parameters
    ----------
    message : str
        What is wrong: the key, the value found and what was expected.
    path : str
        The file (``<string>`` for text not read from a file).
    line, column : int
        1-based position of the offending token (column 1 for a whole line).

    Notes
    -----
    ``str(error)`` is the one line the CLI prints: ``path:line:column: message``.
    """

    def __init__(self, message: str, path: str = "<string>", line: int = 1, column: int = 1):
        self.message = message
        self.path = path
        self.line = line
        self.column = column
        super().__init__(f"{path}:{line}:{column}: {message}")


class SettingError(ValueError):
    """An environment variable csgcheck reads (``$CSGCHECK_TOOL_TIMEOUT``,
    ``$CSGCHECK_MAX_MEMORY``) holds a value it cannot use: a user's mistake, one line, exit 2.
    The message names the variable, the value (cut short) and what was expected."""


def shown_setting(name: str, text: str) -> str:
    """``NAME='value'`` for an error line, a long value cut to its start and its length."""
    value = text if len(text) <= 40 else f"{text[:20]}... ({len(text)} characters)"
    return f"{name}={value!r}"
