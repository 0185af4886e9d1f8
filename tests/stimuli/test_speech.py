"""The optional espeak-ng speech track: words start at their synthesis times; muxed as audio."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np
import pytest

from stimuli import speech
from stimuli.encode import encode_mp4, probe

pytestmark = pytest.mark.skipif(not speech.available(), reason="espeak-ng is not installed")


def _samples(path: Path) -> np.ndarray:
    with wave.open(str(path)) as w:
        return np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(float)


def test_words_sound_only_from_their_start_times(tmp_path: Path) -> None:
    words = [["hello", 0.50, 0.90], ["there", 1.40, 1.80]]
    path = speech.speech_track(words, 2.5, tmp_path / "s.wav")
    assert path is not None
    x = _samples(path)
    rate = speech.RATE
    assert x.size == int(round(2.5 * rate))

    def energy(t0: float, t1: float) -> float:
        return float(np.abs(x[int(t0 * rate):int(t1 * rate)]).mean())

    assert energy(0.0, 0.49) == 0.0  # silence before the first word
    assert energy(0.5, 0.8) > 200.0
    assert energy(1.4, 1.7) > 200.0


def test_clip_with_speech_has_an_audio_stream(tmp_path: Path) -> None:
    wav = speech.speech_track([["yes", 0.1, 0.5]], 1.0, tmp_path / "s.wav")
    frames = (np.full((72, 96, 3), 200, np.uint8) for _ in range(25))
    encode_mp4(frames, tmp_path / "a.mp4", 25, 96, 72, audio_path=wav)
    info = probe(tmp_path / "a.mp4")
    assert info.has_audio and info.n_frames == 25 and info.codec == "h264"
