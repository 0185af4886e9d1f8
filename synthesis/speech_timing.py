"""A deterministic speech-timing model for markup without word timings.

GRETA took word times from Festival. Without a synthesiser here, a transparent rule stands in:
each word lasts its syllable count times a syllable duration (emphasised words are lengthened, as
pitch-accented words are in speech), and punctuation adds a pause. The same text always gets the
same times, so stimuli are reproducible. Constants (decisions, see docs/markup-format.md):
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

SYLLABLE_S = 0.2  # s per syllable: 5 syllables/s, an ordinary conversational rate
EMPHASIS_STRETCH = 1.25  # pitch-accented words last 25 % longer
COMMA_PAUSE_S = 0.25  # after , ; : and dashes
SENTENCE_PAUSE_S = 0.5  # after . ! ?
_VOWELS = re.compile(r"[aeiouy\u00e0-\u00ff]+")


def syllables(word: str) -> int:
    """Syllables of a word: vowel groups, minus a silent final e; digits count one each; >= 1."""
    w = word.lower().strip("'")
    digits = sum(ch.isdigit() for ch in w)
    letters = re.sub(r"[^a-z\u00e0-\u00ff]", "", w)
    n = len(_VOWELS.findall(letters))
    if n > 1 and letters.endswith("e") and not letters.endswith(("le", "ee", "ye")):
        n -= 1
    return max(1, n + digits)


@dataclass(frozen=True)
class TimedToken:
    text: str
    start: float
    end: float


def pause_after(punctuation: str) -> float:
    """Silence after a word followed by ``punctuation`` (the strongest mark wins)."""
    if any(c in punctuation for c in ".!?"):
        return SENTENCE_PAUSE_S
    if any(c in punctuation for c in ",;:\u2014\u2013-"):
        return COMMA_PAUSE_S
    return 0.0


def estimate_timings(words: Sequence[str], punctuation: Sequence[str] = (),
                     emphasised: Sequence[bool] = (), start: float = 0.0,
                     syllable_s: float = SYLLABLE_S, extra_pauses: Sequence[float] = ()
                     ) -> list[TimedToken]:
    """Start and end of every word: durations from syllables, pauses from punctuation.

    ``punctuation[i]`` is the text between word i and word i+1 that is not a word;
    ``extra_pauses[i]`` adds explicit silence after word i (the markup's ``<pause/>``).
    """
    out: list[TimedToken] = []
    t = start
    for i, w in enumerate(words):
        d = syllables(w) * syllable_s
        if i < len(emphasised) and emphasised[i]:
            d *= EMPHASIS_STRETCH
        out.append(TimedToken(w, t, t + d))
        t += d
        if i < len(punctuation):
            t += pause_after(punctuation[i])
        if i < len(extra_pauses):
            t += extra_pauses[i]
    return out
