"""Stimulus sets for perceptual studies: paired clips of the GRETA-style mannequin, checked.

design (TOML) -> synthesis (per clip) -> avatar posing + pyrender offscreen -> H.264 MP4
(content-addressed cache, process pool or Dask) -> manifest.json + quality checks -> previews.
Importing this package is cheap: pyrender is loaded only when something renders.
"""

__version__ = "0.1.0"
