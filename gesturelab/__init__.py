"""The `gesturelab` command: composes synthesis, stimuli, study_app and analysis."""

__version__ = "0.1.0"
