"""What every gesturelab package shares and none owns: the input-error type and the file grammar.

``common`` sits below ``synthesis``, ``stimuli``, ``study_app`` and ``analysis`` and imports none
of them (nor anything outside the standard library), so each can use it without breaking the
one-way flow of docs/architecture.md. It holds:

- :mod:`common.errors`: :class:`InputError`, the one error type for a hand-written file or value
  that cannot be used, naming file, line, key and cause;
- :mod:`common.tomlfile`: reading TOML with the line of every table and key (``tomllib`` reports
  lines only for syntax errors);
- :mod:`common.spec`: declarative constraint tables (type, range, choices, required) that every
  file format of the project is checked with, so a rule and its message are written once.
"""
