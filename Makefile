# gesturelab: one-command set-up, demo and tests on a fresh Debian machine with Python 3.11+.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
# Debian packages the project needs: Chromium for the browser tests and the clip playback check,
# ffmpeg for ffprobe in the stimulus checks, Festival (the paper's TTS: word and stress times, audio) with a voice and
# espeak-ng (its fallback) for speech tracks, Mesa for EGL rendering.
APT_PACKAGES := chromium ffmpeg espeak-ng festival festvox-us-slt-hts libegl1 libgl1-mesa-dri libgles2

.PHONY: setup system-deps demo test check-designs lint bench clean

setup: system-deps $(STAMP)

system-deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ]; then \
	    echo "installing Debian packages:$$missing"; \
	    DEBIAN_FRONTEND=noninteractive apt-get update -q && \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $$missing; \
	  else echo "warning: missing Debian packages (run as root to install):$$missing"; fi; \
	fi

# Last step: the character avatar's CC0 assets, the pinned anny wheel fetched with
# `pip download --no-deps`, verified and extracted into ~/.cache/gesturelab/assets
# (stimuli/assets.py; needs PyPI once per machine; docs/character.md).
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"
	$(PY) -m stimuli.assets
	touch $(STAMP)

demo: setup
	$(VENV)/bin/gesturelab demo

# lint first: a lint or type error fails `make test`, and so CI (.ci/run)
# one pytest worker per core (pytest-xdist); a test file stays on one worker (--dist loadfile), so
# module fixtures (a private PostgreSQL cluster, a served app) are made once; `TEST_WORKERS=0`
# runs it in one process
TEST_WORKERS ?= auto
test: lint
	PYOPENGL_PLATFORM=egl $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# on demand, not in `make test`: the shipped paper-study1 designs built in full (640x480, 95 clips
# each, about 3.5 min per design on 2 cores): checks, no repeated clips, every refined pair
# perceptible (tests/stimuli/test_shipped_designs.py)
check-designs: setup
	GESTURELAB_FULL_DESIGNS=1 PYOPENGL_PLATFORM=egl $(PY) -m pytest -q tests/stimuli/test_shipped_designs.py

# ruff on the whole tree; mypy on the packages listed in pyproject.toml's [tool.mypy]
lint: setup
	$(VENV)/bin/ruff check .
	$(PY) -m mypy

bench: setup
	PYOPENGL_PLATFORM=egl $(PY) bench/synthesis.py
	PYOPENGL_PLATFORM=egl $(PY) bench/render.py
	$(PY) bench/app.py
	$(PY) bench/dashboard.py
	$(PY) bench/analysis.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache build *.egg-info
