"""Optional speech track: each word spoken by espeak-ng, placed at its synthesis word time.

Why per word: the gesture strokes are anchored to word times from ``synthesis.speech_timing``;
placing every word's audio at its own start keeps speech and strokes aligned without a full TTS
prosody model (basic, as documented). A word longer than its slot is cut at the next word's start.
Without espeak-ng the clip simply has no audio (``available()`` tells the build).
"""

from __future__ import annotations

import io
import shutil
import subprocess
import wave
from collections.abc import Sequence
from pathlib import Path

import numpy as np

RATE = 22050  # espeak-ng's native sample rate


def available() -> bool:
    return shutil.which("espeak-ng") is not None


def speak(word: str, wpm: int = 190) -> np.ndarray:
    """Mono int16 samples of one word (espeak-ng to stdout, no temporary files)."""
    out = subprocess.run(["espeak-ng", "-s", str(wpm), "--stdout", word], capture_output=True,
                         check=True)
    with wave.open(io.BytesIO(out.stdout)) as w:
        if w.getframerate() != RATE or w.getsampwidth() != 2:
            raise RuntimeError("unexpected espeak-ng output format")
        return np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")


def speech_track(words: Sequence[Sequence[str | float]], duration_s: float,
                 path: str | Path) -> Path | None:
    """A WAV of ``duration_s`` with each (text, start, end) word at ``start``; None if no espeak."""
    if not available() or not words:
        return None
    total = int(round(duration_s * RATE))
    buf = np.zeros(total, dtype=np.float64)
    starts = [float(w[1]) for w in words]
    for i, w in enumerate(words):
        text, start = str(w[0]), float(w[1])
        nxt = starts[i + 1] if i + 1 < len(words) else duration_s
        samples = speak(text).astype(np.float64)
        # espeak pads each utterance with silence: trim it so the word starts on time
        loud = np.nonzero(np.abs(samples) > 300)[0]
        if loud.size:
            samples = samples[loud[0]:loud[-1] + 1]
        a = int(round(start * RATE))
        b = min(total, int(round(max(nxt, start + 0.05) * RATE)), a + samples.size)
        if a < total and b > a:
            fade = np.ones(b - a)
            n = min(200, b - a)
            fade[-n:] = np.linspace(1.0, 0.0, n)
            buf[a:b] += samples[: b - a] * fade
    pcm = np.clip(buf, -32768, 32767).astype("<i2")
    path = Path(path)
    with wave.open(str(path), "wb") as wav:
        wav.setnchannels(1)
        wav.setsampwidth(2)
        wav.setframerate(RATE)
        wav.writeframes(pcm.tobytes())
    return path
