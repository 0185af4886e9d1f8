"""The one error type for input a person wrote: a file, a table, a value, with where it is.

Why one type: a researcher fixes a design file, a study config or a lexicon the same way (open the
file at the line, read the key and the allowed values), so every format reports the same four
things. Packages subclass it to say which format failed (``SynthesisInputError``, ``DesignError``,
``ConfigError``, ``ExclusionRulesError``), and callers that only want "bad input" catch this.
"""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """A hand-written file or value that cannot be used; the message is ``file:line: key: cause``.

    ``cause`` is the bare reason, ``file`` the file (None for an in-memory mapping), ``line`` the
    1-based line of the offending key or table (None when unknown), ``key`` its dotted name.
    """

    def __init__(self, cause: str, file: str | Path | None = None, line: int | None = None,
                 key: str | None = None) -> None:
        self.cause = cause
        self.file = str(file) if file is not None else None
        self.line = line
        self.key = key
        super().__init__(self._format())

    def _format(self) -> str:
        where = self.file or ""
        if self.line is not None:
            where = f"{where}:{self.line}" if where else f"line {self.line}"
        text = f"{self.key}: {self.cause}" if self.key else self.cause
        return f"{where}: {text}" if where else text
