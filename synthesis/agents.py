"""Agent profiles: an individual's default expressivity, spatial factors and handedness (TOML).

The paper's "agent definition": personal defaults for the six dimensions, supplanted locally by
markup tags and, for a study, by explicit overrides. Per-agent spatial factors (f_h, f_v, f_f)
replace the mapping profile's, so two agents can use space differently at the same spc.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from common.spec import Table, choice, number, text
from common.tomlfile import read_toml

from .errors import SynthesisInputError
from .expressivity import Expressivity, expressivity_table
from .vocab import ARMS

Vec3 = tuple[float, float, float]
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


_CONTRACT_DOC = "contraction factors must be < 1: at 1 or more, spc = -1 would flip the space through the solar plexus"
AGENT_FILE = Table({
    "agent": Table({
        "name": text(None, min_len=1),
        "handedness": choice(ARMS, "right"),
        "description": text(""),
        "profile": text(None, min_len=1, doc="the mapping profile used when the caller names none"),
    }),
    "expressivity": expressivity_table(),
    "spatial": Table({
        "expand": Table({f: number(0, 2) for f in _FACTORS}, what="spatial factor"),
        "contract": Table({f: number(0, 1, high_open=True, doc=_CONTRACT_DOC) for f in _FACTORS},
                          what="spatial factor"),
    }, what="spatial table"),
}, what="section")
"""An agent file (docs/model.md "Inputs", examples/agents/)."""


def load_agent(path: str | Path) -> Agent:
    """Read and check an agent TOML file (format: :data:`AGENT_FILE`)."""
    p = Path(path)
    doc = read_toml(p, SynthesisInputError)
    v = AGENT_FILE.parse(doc.data, doc, error=SynthesisInputError)
    meta, spatial = v["agent"], v["spatial"]
    sides = {side: tuple(spatial[side][f] for f in _FACTORS) for side in ("expand", "contract")}
    values = {k: x for k, x in v["expressivity"].items() if x is not None}
    return Agent(
        name=meta["name"] or p.stem,
        handedness=meta["handedness"],
        expressivity=Expressivity.from_mapping(values),
        expand=(sides["expand"][0], sides["expand"][1], sides["expand"][2]),
        contract=(sides["contract"][0], sides["contract"][1], sides["contract"][2]),
        description=meta["description"],
        profile=meta["profile"],
        source=str(p),
    )


def resolve_agent(agent: Agent | str | Path | None) -> Agent:
    """An Agent from an Agent, a TOML path, or None (the generic agent)."""
    if agent is None:
        return default_agent()
    if isinstance(agent, Agent):
        return agent
    return load_agent(agent)
