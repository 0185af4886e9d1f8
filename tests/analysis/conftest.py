"""Makes the hand-made export helpers importable as ``analysis_handmade`` (importlib mode)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
