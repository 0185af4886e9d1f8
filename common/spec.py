"""Declarative constraint tables for hand-written files: one rule, one message, written once.

Why: before this module each file format (lexicon, agent, profile, presets, design, study config,
exclusions) had its own hand-written checks, and the same rule drifted (``rt_floor_ms`` capped in
one reader, unbounded in another; "out of range or malformed" without the range). A format is now
a :class:`Table` of :class:`Field` specs; :meth:`Table.parse` checks a parsed TOML mapping against
it and returns plain values with the defaults filled in. Every error is an :class:`InputError`
that names the file, the line, the dotted key and what is allowed (``must be a number in [0, 1],
got 1.5``). Rules between keys (``low <= neutral <= high``) stay with the format's own code, which
raises through :meth:`TomlDoc.error` so they read the same.

Conventions, as in TOML: ``float`` accepts integers (returned as float) but never booleans,
``int`` refuses floats and booleans, numbers must be finite; unknown keys are errors (a typo in a
key silently ignored is a study run with the wrong setting).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .errors import InputError
from .tomlfile import TomlDoc


class _Required:
    """The default of a key that must be present."""

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()

_KIND_WORDS = {"str": "text", "int": "an integer", "float": "a number", "bool": "true or false",
               "list": "a list", "any": "a value"}


def _fmt(v: Any) -> str:
    """A bound or a choice as a message shows it: 0.5, 1 (not 1.0), 'text'."""
    if isinstance(v, float):
        return f"{v:g}"
    return repr(v) if isinstance(v, str) else str(v)


@dataclass(frozen=True)
class Field:
    """One key's rule: its type, default and the values it may take.

    ``kind`` is one of ``str``, ``int``, ``float``, ``bool``, ``list``, ``any``; ``low``/``high``
    bound numbers (closed unless ``low_open``/``high_open``) and ``min_len``/``max_len`` bound the
    length of text and lists; ``choices`` lists the allowed values; ``pattern`` is a full-match
    regular expression for text, ``pattern_doc`` the words that explain it; ``items`` checks each
    element of a list, ``entries`` each position of a fixed-length list (``[X, Y, Z]`` sector
    names: a different rule per place); ``unique`` refuses repeated elements; ``check`` is a last
    rule that returns an error text or None, for what the others cannot say.
    """

    kind: str
    default: Any = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[Any, ...] | None = None
    pattern: str | None = None
    pattern_doc: str = ""
    min_len: int | None = None
    max_len: int | None = None
    items: Field | Table | None = None
    unique: bool = False
    check: Callable[[Any], str | None] | None = None
    doc: str = ""
    entries: tuple[Field, ...] | None = None
    entry_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in _KIND_WORDS:
            raise ValueError(f"unknown field kind {self.kind!r}")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def describe(self) -> str:
        """What the field allows, in the words an error message uses."""
        if self.choices is not None:
            return "one of " + ", ".join(_fmt(c) for c in self.choices)
        word = _KIND_WORDS[self.kind]
        if self.kind in ("int", "float") and (self.low is not None or self.high is not None):
            if self.low is not None and self.high is not None:
                lb = "(" if self.low_open else "["
                rb = ")" if self.high_open else "]"
                return f"{word} in {lb}{_fmt(self.low)}, {_fmt(self.high)}{rb}"
            if self.low is not None:
                return f"{word} {'>' if self.low_open else '>='} {_fmt(self.low)}"
            return f"{word} {'<' if self.high_open else '<='} {_fmt(self.high)}"
        if self.kind == "str":
            if self.pattern_doc:
                word = f"text of {self.pattern_doc}"
            if self.max_len is not None:
                word += f" of {self.min_len or 0} to {self.max_len} characters"
            elif self.min_len:
                word = f"non-empty {word}" if self.min_len == 1 else word
            return word
        if self.kind == "list" and self.entries is not None:
            names = self.entry_names or tuple(e.describe() for e in self.entries)
            return "a list [" + ", ".join(names) + "]"
        if self.kind == "list":
            items = self.items
            if isinstance(items, Field) and items.choices is not None:
                inner = " of values from " + ", ".join(_fmt(c) for c in items.choices)
            else:
                inner = f" of {items.describe()}" if items is not None else ""
            size = ""
            if self.min_len and self.max_len is not None:
                size = f" with {self.min_len} to {self.max_len} entries"
            elif self.min_len:
                size = " with at least one entry" if self.min_len == 1 else f" of at least {self.min_len}"
            elif self.max_len is not None:
                size = f" of at most {self.max_len} entries"
            return f"a list{inner}{size}" + (" without repeats" if self.unique else "")
        return word

    def validate(self, value: Any, doc: TomlDoc, path: tuple[Any, ...],
                 error: type[InputError]) -> Any:
        """The checked value (floats for ``float``, a list for ``list``); else ``error``."""
        def fail(cause: str | None = None) -> InputError:
            note = f" ({self.doc})" if self.doc else ""
            return doc.error(cause or f"must be {self.describe()}, got {value!r}{note}", *path,
                             error=error)

        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise fail()
        elif kind in ("int", "float"):
            if isinstance(value, bool) or not isinstance(value, int | float) or (
                    kind == "int" and not isinstance(value, int)):
                raise fail()
            if isinstance(value, float) and not math.isfinite(value):
                raise fail()
            if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
                raise fail()
            if self.high is not None and (value > self.high or (self.high_open and value == self.high)):
                raise fail()
            if kind == "float":
                value = float(value)
        elif kind == "str":
            if not isinstance(value, str):
                raise fail()
            if (self.min_len is not None and len(value) < self.min_len) or (
                    self.max_len is not None and len(value) > self.max_len):
                raise fail()
            if self.pattern is not None and not re.fullmatch(self.pattern, value):
                raise fail()
        elif kind == "list":
            if not isinstance(value, list):
                raise fail()
            if (self.min_len is not None and len(value) < self.min_len) or (
                    self.max_len is not None and len(value) > self.max_len):
                raise fail()
            if self.entries is not None:
                if len(value) != len(self.entries):
                    raise fail()
                value = [e.validate(v, doc, (*path, i), error)
                         for i, (e, v) in enumerate(zip(self.entries, value, strict=True))]
            if self.items is not None:
                value = [_check(self.items, v, doc, (*path, i), error) for i, v in enumerate(value)]
            if self.unique:
                seen: list[Any] = []
                for v in value:
                    if v in seen:
                        raise fail(f"lists {v!r} twice")
                    seen.append(v)
        if self.choices is not None and value not in self.choices:
            close = difflib.get_close_matches(value, [str(c) for c in self.choices], n=1) \
                if isinstance(value, str) else []
            hint = f"; did you mean {close[0]!r}?" if close else ""
            note = f" ({self.doc})" if self.doc else ""
            raise fail(f"must be {self.describe()}, got {value!r}{note}{hint}")
        if self.check is not None:
            problem = self.check(value)
            if problem:
                raise fail(problem)
        return value


@dataclass(frozen=True)
class Table:
    """A TOML table's rules: its named keys, and optionally a rule for any other key.

    ``fields`` are the known keys (each a :class:`Field` or a nested :class:`Table`); ``other``
    checks keys not in ``fields`` (a map such as ``tolerances = {name = number}``), whose names
    may be restricted to ``other_keys``; without ``other`` an unknown key is an error that lists
    the allowed ones. ``what`` names a key of this table in messages ("rule", "dimension"). A
    nested table absent from its parent reads as its defaults, or as None when ``optional``
    (where "absent" means something, e.g. a key pose without a separate left-arm pose).
    """

    fields: Mapping[str, Field | Table] = field(default_factory=dict)
    other: Field | Table | None = None
    other_keys: tuple[str, ...] | None = None
    what: str = "key"
    required: bool = False
    doc: str = ""
    optional: bool = False

    def describe(self) -> str:
        return self.doc or "a table"

    def allowed(self) -> tuple[str, ...]:
        return (*self.fields, *(self.other_keys or ()))

    def parse(self, value: Any, doc: TomlDoc | None = None, path: tuple[Any, ...] = (),
              error: type[InputError] = InputError) -> dict[str, Any]:
        """Check ``value`` (a mapping) and return its keys with every default filled in.

        Nested tables come back as dicts of their own; a nested table absent from the input is
        its defaults (an absent optional table reads as an empty one).
        """
        doc = doc if doc is not None else TomlDoc({})
        if not isinstance(value, Mapping):
            raise doc.error(f"must be a table, got {value!r}", *path, error=error)
        out: dict[str, Any] = {}
        for key, v in value.items():
            spec = self.fields.get(key)
            if spec is None:
                if self.other is None or (self.other_keys is not None and key not in self.other_keys):
                    allowed = ", ".join(self.allowed()) or "none"
                    raise doc.error(f"unknown {self.what} {key!r}; allowed: {allowed}",
                                    *path, error=error, at=(*path, key))
                spec = self.other
            out[key] = _check(spec, v, doc, (*path, key), error)
        for key, spec in self.fields.items():
            if key in out:
                continue
            if isinstance(spec, Table):
                if spec.required:
                    raise doc.error(f"missing; it must be {spec.describe()}", *path, key,
                                    error=error)
                out[key] = None if spec.optional else spec.parse({}, doc, (*path, key), error)
            elif spec.required:
                raise doc.error(f"missing; it must be {spec.describe()}", *path, key, error=error)
            else:
                out[key] = spec.default
        return out


def _check(spec: Field | Table, value: Any, doc: TomlDoc, path: tuple[Any, ...],
           error: type[InputError]) -> Any:
    if isinstance(spec, Table):
        return spec.parse(value, doc, path, error)
    return spec.validate(value, doc, path, error)


# ------------------------------------------------------------------ shorthands for declaring specs
def number(low: float | None = None, high: float | None = None, default: Any = None, *,
           low_open: bool = False, high_open: bool = False, doc: str = "") -> Field:
    """A finite number (integers accepted, returned as float)."""
    return Field("float", default, low, high, low_open, high_open, doc=doc)


def integer(low: int | None = None, high: int | None = None, default: Any = None, *,
            doc: str = "") -> Field:
    return Field("int", default, low, high, doc=doc)


def flag(default: Any = None, *, doc: str = "") -> Field:
    return Field("bool", default, doc=doc)


def text(default: Any = None, *, min_len: int | None = None, max_len: int | None = None,
         pattern: str | None = None, pattern_doc: str = "", doc: str = "") -> Field:
    return Field("str", default, min_len=min_len, max_len=max_len, pattern=pattern,
                 pattern_doc=pattern_doc, doc=doc)


def choice(choices: tuple[Any, ...] | list[Any], default: Any = None, *, doc: str = "") -> Field:
    """One of a fixed set of values (text or numbers)."""
    kinds = {type(c) for c in choices}
    kind = "str" if kinds == {str} else "int" if kinds == {int} else "any"
    return Field(kind, default, choices=tuple(choices), doc=doc)


def tuple_of(*entries: Field, names: tuple[str, ...] = (), default: Any = None,
             doc: str = "") -> Field:
    """A fixed-length list whose i-th value follows ``entries[i]`` (e.g. ``[X, Y, Z]`` sectors);
    ``names`` name the places in messages ("a list [X, Y, Z]")."""
    return Field("list", default, entries=tuple(entries), entry_names=names, doc=doc)


def list_of(items: Field | Table | None = None, default: Any = None, *, min_len: int | None = None,
            max_len: int | None = None, unique: bool = False, doc: str = "") -> Field:
    return Field("list", default, min_len=min_len, max_len=max_len, items=items, unique=unique,
                 doc=doc)
