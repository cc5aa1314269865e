"""Text that reaches a CI log, a terminal, a job summary or JUnit XML, escaped for each one's
grammar: one function per grammar, and every line csgcheck prints goes through one of them.

A scene's name is its file's name, so it can hold anything a file name can: control
characters (ESC starts a terminal's escape sequence; CR and LF end a line), bytes that are not
UTF-8 (Python hands them over as lone surrogates, ``os.fsdecode``'s ``surrogateescape``), and
text a CI reads as an instruction. The grammars:

- **A log line** (:func:`log_line`, for every line csgcheck prints that is *not* a workflow
  command): GitHub's runner reads each line of a step's stdout and stderr as a command when,
  after ``TrimStart()`` (any leading white space), it starts with ``::`` (``TryParseV2``), or
  when it holds ``##[`` *anywhere* (the older ``##[command]data`` form, ``TryParse``, still
  tried after it): ``actions/runner`` ``src/Runner.Common/ActionCommand.cs`` and
  ``src/Runner.Worker/ActionCommandManager.cs`` ``TryProcessCommand``. Such a line could
  annotate, set an output, mask text, or send ``::stop-commands::TOKEN``, after which the
  runner ignores the real annotations. So a plain line's leading ``::`` is shown as ``\\x3a:``
  and every ``##[`` as ``##\\x5b``; the runner's line reader (.NET ``StreamReader.ReadLine``)
  ends a line at CR as well as at LF, and both are escaped in the text.
- **A workflow command** (:func:`workflow_command`): the properties and message escaped as
  ``@actions/core`` ``command.ts`` does (``%``, CR, LF; ``:`` and ``,`` in properties), after
  :func:`printable`, so a name's control characters are visible there too.
- **Markdown** (:func:`markdown_text`, the job summary): :func:`printable`, then each ASCII
  punctuation character Markdown could act on backslash-escaped (CommonMark 0.31 §2.4: any
  ASCII punctuation may be; GFM reads ``\\|`` in a table cell as a literal bar, and GitHub
  reads ``$`` as maths).
- **XML 1.0** (:func:`xml_text`, JUnit): characters outside XML 1.0's ``Char`` production
  (§2.2: tab, LF, CR, U+0020–U+D7FF, U+E000–U+FFFD, U+10000–U+10FFFF) cannot be written at
  all, not even as character references; lxml refuses them (``ValueError: All strings must be
  XML compatible``). They are shown escaped, never dropped.

Every escape is written as Python writes it in a string literal: ``\\x1b``, ``\\n``, ``\\r``,
``\\t``, ``\\u2028``, ``\\U000e0001``, and a byte that is not UTF-8 as ``\\xff`` (the byte,
as ``bytes`` ``backslashreplace`` shows it). A backslash itself is left as it is, so that paths
and a tool's messages stay readable; an escape in the output may therefore also have been
typed by whoever named the file, never the other way round: nothing raw gets through.
"""

from __future__ import annotations

import unicodedata

from csgcheck.translators.escape import ESCAPED_CATEGORIES, escape_char

# The Unicode categories :func:`printable` escapes, and how (translators/escape.py, whose
# comments escape the same): controls (C0, DEL, C1), format characters (bidirectional
# overrides that reorder what a reader sees, zero-width characters that .NET's culture-aware
# ``StartsWith`` and ``IndexOf`` skip), lone surrogates (bytes that were not UTF-8), line and
# paragraph separators, and unassigned code points (U+FFFE, U+FFFF and the other
# noncharacters among them), each as a Python string literal writes it.

#: Characters Markdown may act on in running text or a table cell (backslash-escaped there).
MARKDOWN_SPECIAL = frozenset("\\`*_[]<>|#!~&$")
#: Categories of marks a culture-aware .NET comparison may ignore between ``#`` and ``[`` or
#: before ``::`` (combining and enclosing marks; format characters are escaped already).
_IGNORABLE = frozenset({"Mn", "Me"})


def _needs_escape(c: str) -> bool:
    return unicodedata.category(c) in ESCAPED_CATEGORIES


def printable(text: str) -> str:
    """``text`` with every character a terminal or a log would act on, or could not show,
    escaped (:data:`ESCAPED_CATEGORIES`): what a name or a tool's message becomes before it
    is put on any line. Idempotent: its output has nothing left to escape."""
    if text.isprintable() and text.isascii():  # the common case, at C speed
        return text
    return "".join(escape_char(c) if _needs_escape(c) else c for c in text)


def log_line(text: str) -> str:
    """One line for a CI log or a terminal that GitHub's runner cannot read as a workflow
    command (module docstring): :func:`printable`, a leading ``::`` (after white space and
    marks) shown as ``\\x3a:``, and each ``##[`` (marks between ignored) as ``##\\x5b``."""
    s = printable(text)
    if ":" not in s and "[" not in s:
        return s
    return _defuse_old_form(_defuse_leading_colons(s))


def log_lines(text: str) -> str:
    """Text of several lines for a log: each line through :func:`log_line` (a line break is
    kept as one, not shown escaped)."""
    return "\n".join(log_line(line) for line in text.split("\n"))


def _significant(s: str, i: int) -> int:
    """The index of the first character at or after ``i`` that is not white space or a mark."""
    while i < len(s) and (s[i].isspace() or unicodedata.category(s[i]) in _IGNORABLE):
        i += 1
    return i


def _defuse_leading_colons(s: str) -> str:
    i = _significant(s, 0)
    if i < len(s) and s[i] == ":":
        j = i + 1
        while j < len(s) and unicodedata.category(s[j]) in _IGNORABLE:
            j += 1
        if j < len(s) and s[j] == ":":
            return f"{s[:i]}\\x3a{s[i + 1 :]}"
    return s


def _defuse_old_form(s: str) -> str:
    """Each ``[`` after two ``#`` (with only marks between them) as ``\\x5b``."""
    if "#" not in s:
        return s
    out, last = [], ["", ""]  # the two significant characters before this one
    for c in s:
        if c == "[" and last == ["#", "#"]:
            out.append("\\x5b")
            last = ["#", "["]
            continue
        out.append(c)
        if unicodedata.category(c) not in _IGNORABLE:
            last = [last[1], c]
    return "".join(out)


def log_json(text: str) -> str:
    """JSON text (``json.dumps``' default ``ensure_ascii``: no control character, no byte that
    is not ASCII) for a log: each ``##[``, which JSON holds only inside a string, written
    ``##\\u005b`` there, the same string to a JSON reader; no line of it starts with ``::``."""
    return text.replace("##[", "##\\u005b")


# ------------------------------------------------------------------ GitHub's workflow commands
def _command_data(text: str) -> str:
    return printable(text).replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _command_property(text: str) -> str:
    return _command_data(text).replace(":", "%3A").replace(",", "%2C")


def workflow_command(
    kind: str, message: str, title: str, file: str | None = None, line: int | None = None, col: int | None = None
) -> str:
    """One workflow command line (``::error file=F,line=L,col=C,title=T::MESSAGE``), the only
    lines csgcheck means a CI to read as commands: ``kind`` is csgcheck's own (``error``,
    ``warning``), the rest escaped (module docstring); ``line`` and ``col`` (1-based, GitHub's
    "Workflow commands" documentation) only with a ``file``."""
    where = [f"file={_command_property(file)}"] if file else []
    if file and line is not None:
        where.append(f"line={int(line)}")
        if col is not None:
            where.append(f"col={int(col)}")
    props = where + [f"title={_command_property(title)}"]
    return f"::{kind} {','.join(props)}::{_command_data(message)}"


# ------------------------------------------------------------------ Markdown and XML
def markdown_text(text: str) -> str:
    """``text`` for running Markdown or a GFM table cell: :func:`printable`, then
    :data:`MARKDOWN_SPECIAL` backslash-escaped (module docstring)."""
    s = printable(text)
    return "".join(f"\\{c}" if c in MARKDOWN_SPECIAL else c for c in s)


def markdown_code(text: str) -> str:
    """``text`` as a Markdown code span: fenced by one backtick more than its longest run of
    backticks (CommonMark 0.31 §6.1), so nothing inside is read as Markdown."""
    s = printable(text)
    run = longest = 0
    for c in s:
        run = run + 1 if c == "`" else 0
        longest = max(longest, run)
    fence = "`" * (longest + 1)
    return f"{fence} {s} {fence}" if longest else f"{fence}{s}{fence}"


def _xml_char(c: str) -> bool:
    n = ord(c)
    return n in (0x9, 0xA, 0xD) or 0x20 <= n <= 0xD7FF or 0xE000 <= n <= 0xFFFD or 0x10000 <= n <= 0x10FFFF


def xml_text(text: str) -> str:
    """``text`` with every character XML 1.0 cannot hold escaped (module docstring); markup
    is the XML writer's to escape."""
    if text.isascii() and text.isprintable():
        return text
    return "".join(c if _xml_char(c) else escape_char(c) for c in text)
