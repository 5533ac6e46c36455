"""Moved to :mod:`plan_survey.mavlink.enums` (issue 13); this name stays for old imports."""
from ..mavlink.enums import *  # noqa: F401,F403
from ..mavlink.enums import COMMAND_NAMES  # noqa: F401
