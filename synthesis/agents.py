"""Agent profiles: an individual's default expressivity, spatial factors and handedness (TOML).

The paper's "agent definition": personal defaults for the six dimensions, supplanted locally by
markup tags and, for a study, by explicit overrides. Per-agent spatial factors (f_h, f_v, f_f)
replace the mapping profile's, so two agents can use space differently at the same spc.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import SynthesisInputError, load_toml
from .expressivity import Expressivity, check_value
from .vocab import ARMS

Vec3 = tuple[float, float, float]
_TOP = {"agent", "expressivity", "spatial"}
_AGENT = {"name", "handedness", "description", "profile"}
_FACTORS = ("f_h", "f_v", "f_f")


@dataclass(frozen=True)
class Agent:
    name: str = "generic"
    handedness: str = "right"
    expressivity: Expressivity = field(default_factory=Expressivity)
    # (f_h, f_v, f_f) per sign of spc; None entries fall back to the mapping profile's factors.
    expand: tuple[float | None, float | None, float | None] = (None, None, None)
    contract: tuple[float | None, float | None, float | None] = (None, None, None)
    description: str = ""
    profile: str | None = None  # preferred mapping profile, used when the caller names none
    source: str = ""

    def factors(self, spc: float, profile_expand: Vec3, profile_contract: Vec3) -> Vec3:
        """This agent's spatial factors for the sign of spc (its own where set, else the profile's)."""
        own, base = (self.expand, profile_expand) if spc >= 0 else (self.contract, profile_contract)
        x, y, z = (b if o is None else o for o, b in zip(own, base, strict=True))
        return (x, y, z)


def default_agent() -> Agent:
    """The generic agent: every dimension at its default, right-handed, the profile's factors."""
    return Agent()


def load_agent(path: str | Path) -> Agent:
    """Read and check an agent TOML file (format: docs/model.md "Inputs", examples/agents/)."""
    p = Path(path)
    data, lines, _ = load_toml(p)

    def fail(cause: str, *where: Any) -> SynthesisInputError:
        return SynthesisInputError(cause, p, lines.line(*where) or 1)

    for k in data:
        if k not in _TOP:
            raise fail(f"unknown section or key {k!r}; expected {', '.join(sorted(_TOP))}", k)
    meta = data.get("agent", {})
    for k in meta:
        if k not in _AGENT:
            raise fail(f"unknown [agent] key {k!r}; expected {', '.join(sorted(_AGENT))}",
                       "agent", k)
    handed = meta.get("handedness", "right")
    if handed not in ARMS:
        raise fail(f"handedness must be 'right' or 'left', got {handed!r}", "agent", "handedness")
    values: dict[str, float] = {}
    for k, v in data.get("expressivity", {}).items():
        try:
            values[k] = check_value(k, v)
        except ValueError as exc:
            raise fail(str(exc), "expressivity", k) from None
    spatial = data.get("spatial", {})
    sides: dict[str, tuple[float | None, float | None, float | None]] = {}
    for k in spatial:
        if k not in ("expand", "contract"):
            raise fail(f"unknown [spatial] table {k!r}; expected expand, contract", "spatial", k)
    for side in ("expand", "contract"):
        table = spatial.get(side, {})
        for k in table:
            if k not in _FACTORS:
                raise fail(f"unknown spatial factor {k!r}; expected f_h, f_v, f_f",
                           "spatial", side, k)
        vals = []
        for k in _FACTORS:
            v = table.get(k)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)
                                  or not 0.0 <= v <= 2.0):
                raise fail(f"spatial.{side}.{k} must be a number in [0, 2], got {v!r}",
                           "spatial", side, k)
            vals.append(None if v is None else float(v))
        if side == "contract" and any(v is not None and v >= 1.0 for v in vals):
            raise fail("contraction factors must be < 1 (spc = -1 would flip the space through "
                       "the solar plexus)", "spatial", side)
        sides[side] = (vals[0], vals[1], vals[2])
    return Agent(
        name=str(meta.get("name", p.stem)),
        handedness=handed,
        expressivity=Expressivity.from_mapping(values),
        expand=sides["expand"],
        contract=sides["contract"],
        description=str(meta.get("description", "")),
        profile=meta.get("profile"),
        source=str(p),
    )


def resolve_agent(agent: Agent | str | Path | None) -> Agent:
    """An Agent from an Agent, a TOML path, or None (the generic agent)."""
    if agent is None:
        return default_agent()
    if isinstance(agent, Agent):
        return agent
    return load_agent(agent)
