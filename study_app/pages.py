"""Participant pages: one HTML page whose steps (consent, demographics, instructions, practice,
trials, questionnaire, code) are driven by static/study.js through the public API.

The page itself holds no participant data; JavaScript keeps the participant id and token in
localStorage so a reload or a browser crash resumes at the first unanswered trial.
"""

from __future__ import annotations

from flask import Blueprint, render_template
from flask.typing import ResponseReturnValue

from .state import app_state

bp = Blueprint("pages", __name__)


@bp.get("/")
def landing() -> ResponseReturnValue:
    st = app_state()
    return render_template("study.html", cfg=st.cfg, options=st.cfg.options)
