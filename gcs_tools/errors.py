"""The errors gcs_tools raises for things a user can fix.

The command line prints these as one line and exits non-zero; anything
else is a bug and keeps its traceback.
"""
from __future__ import annotations


class FileFormatError(ValueError):
    """A file that can't be read as what it claims to be: names the file and,
    where there is one, the line (``path:line: message``, as compilers do)."""

    def __init__(self, path, message: str, line: int | None = None):
        self.path, self.line, self.message = str(path), line, message
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {message}")


class GcsError(RuntimeError):
    """The vehicle did not answer, or refused: the message says which and why."""
