"""Expressive gesture synthesis after Hartmann, Mancini & Pelachaud (2005), GRETA.

Data flows one way: markup + lexicon + expressivity -> GesturePlan -> Animation.
"""

from .agents import Agent, load_agent
from .animation import Animation, RealisedGesture, rest_animation
from .api import (
    plan_gesture,
    plan_utterance,
    synthesize_gesture,
    synthesize_utterance,
)
from .errors import SynthesisInputError, UnmatchedFunctionsError
from .expressivity import Expressivity
from .lexicon import Lexicon, UnknownLexemeError, load_lexicon
from .markup import parse_utterance
from .plan import GesturePlan
from .profiles import Profile, available_profiles, load_profile

__all__ = [
    "Agent", "Animation", "Expressivity", "GesturePlan", "Lexicon", "Profile", "RealisedGesture",
    "SynthesisInputError", "UnknownLexemeError", "UnmatchedFunctionsError", "available_profiles", "load_agent",
    "load_lexicon", "load_profile", "parse_utterance", "plan_gesture", "plan_utterance",
    "rest_animation", "synthesize_gesture", "synthesize_utterance",
]
__version__ = "0.1.0"
