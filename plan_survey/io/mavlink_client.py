"""Moved to :mod:`plan_survey.mavlink.link` (issue 13); this name stays for old imports.

Monkeypatch module constants (``DEFAULT_TIMEOUT_S``, …) on :mod:`plan_survey.mavlink.link`:
this module only re-exports its public names.
"""
from ..mavlink.link import *  # noqa: F401,F403
