"""The six expressivity dimensions as one validated, immutable value."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

from common.spec import REQUIRED, Table, number

from .vocab import DIMENSION_DEFAULTS, DIMENSION_RANGES, DIMENSIONS


def check_value(code: str, value: object) -> float:
    """Validate one dimension value and return it as float; ``ValueError`` names code and range."""
    if code not in DIMENSION_RANGES:
        raise ValueError(
            f"unknown expressivity dimension {code!r}; known codes: {', '.join(DIMENSIONS)}"
        )
    lo, hi = DIMENSION_RANGES[code]
    try:
        v = float(value)  # type: ignore[arg-type]  # unchecked input: float() is the check
    except (TypeError, ValueError):
        raise ValueError(f"{code} must be a number in [{lo:g}, {hi:g}], got {value!r}") from None
    if math.isnan(v) or not lo <= v <= hi:
        raise ValueError(f"{code} = {value!r} is out of range; allowed range is [{lo:g}, {hi:g}]")
    return v


def expressivity_table(*, required: bool = False) -> Table:
    """The six dimensions as a file table (``oac = 0.6`` ...), each within its range.

    Every file that sets expressivity (agent, presets, design bases) declares it with this, so the
    codes and ranges of docs/reference.md are checked the same way everywhere; ``required``: all
    six must be given (a preset), else any subset (an agent's or a base's overrides).
    """
    default = REQUIRED if required else None
    return Table({d: number(lo, hi, default) for d, (lo, hi) in DIMENSION_RANGES.items()},
                 what="dimension")


@dataclass(frozen=True)
class Expressivity:
    """Values of oac, spc, tmp, flt, pwr, rep; construction validates every range."""

    oac: float = DIMENSION_DEFAULTS["oac"]
    spc: float = DIMENSION_DEFAULTS["spc"]
    tmp: float = DIMENSION_DEFAULTS["tmp"]
    flt: float = DIMENSION_DEFAULTS["flt"]
    pwr: float = DIMENSION_DEFAULTS["pwr"]
    rep: float = DIMENSION_DEFAULTS["rep"]

    def __post_init__(self) -> None:
        for code in DIMENSIONS:
            object.__setattr__(self, code, check_value(code, getattr(self, code)))

    @classmethod
    def from_mapping(
        cls, values: Mapping[str, object] | None = None, base: Expressivity | None = None
    ) -> Expressivity:
        """Overlay ``values`` (a dict of codes) on ``base`` (default: the generic agent)."""
        base = base or cls()
        if not values:
            return base
        checked = {str(k): check_value(str(k), v) for k, v in values.items()}
        return replace(base, **checked)

    def with_values(self, **values: float) -> Expressivity:
        return Expressivity.from_mapping(values, base=self)

    def as_dict(self) -> dict[str, float]:
        # Same as dataclasses.asdict (fields in DIMENSIONS order, plain floats) without its
        # recursive deep copy, which cost more than the rest of planning a single gesture.
        return {code: getattr(self, code) for code in DIMENSIONS}


if tuple(f.name for f in fields(Expressivity)) != DIMENSIONS:  # as_dict relies on this order
    raise RuntimeError("Expressivity fields must be exactly vocab.DIMENSIONS, in order")
