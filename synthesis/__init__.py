"""Expressive gesture synthesis after Hartmann, Mancini & Pelachaud (2005), GRETA.

Data flows one way: markup + lexicon + expressivity -> GesturePlan -> Animation.
"""

from .animation import Animation, RealisedGesture, rest_animation
from .expressivity import Expressivity

__all__ = ["Animation", "Expressivity", "RealisedGesture", "rest_animation"]
__version__ = "0.1.0"
