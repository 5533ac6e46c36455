"""Moved to :mod:`plan_survey.mavlink.defs` (issue 13); this name stays for old imports."""
from ..mavlink.defs import *  # noqa: F401,F403
