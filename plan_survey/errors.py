"""Error types with the exit codes the CLI maps them to.

Every error carries one readable line. The CLI prints ``str(error)`` and exits with
``error.exit_code``; no traceback unless ``--debug``.
"""
from __future__ import annotations


class PlanSurveyError(Exception):
    """Base class: an error that the user can act on, with a CLI exit code."""

    exit_code = 1

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message

    def __reduce__(self):
        # picklable with its attributes whatever the subclass's __init__ takes, so that an
        # error raised in a Dask worker process reaches the CLI as itself (docs/tiling.md)
        return (_rebuild, (type(self), self.message, dict(self.__dict__)))


def _rebuild(cls, message: str, state: dict) -> "PlanSurveyError":
    error = cls.__new__(cls)
    Exception.__init__(error, message)
    error.__dict__.update(state)
    return error


class InputError(PlanSurveyError):
    """Bad input (file or parameter). Exit code 2.

    ``source`` names the file or the parameter, ``feature_index`` the offending GeoJSON
    feature (0-based) where there is one.
    """

    exit_code = 2

    def __init__(self, source: str, problem: str, feature_index: int | None = None):
        where = source if feature_index is None else f"{source}: feature {feature_index}"
        super().__init__(f"{where}: {problem}")
        self.source = source
        self.problem = problem
        self.feature_index = feature_index


class CoverageNotCertified(PlanSurveyError):
    """The vantage set could not be certified to see the whole area. Exit code 3."""

    exit_code = 3

    def __init__(self, uncovered_area_m2: float, fraction_seen: float):
        super().__init__(
            f"coverage not certified: {uncovered_area_m2:.3f} m² of the area is not seen "
            f"(fraction seen {fraction_seen:.6f})"
        )
        self.uncovered_area_m2 = uncovered_area_m2
        self.fraction_seen = fraction_seen


class FlownCoverageNotCertified(CoverageNotCertified):
    """The simulated flight's photos do not see the whole area (e.g. a mission without
    capture items takes none). Exit code 3."""

    def __init__(self, uncovered_area_m2: float, fraction_seen: float, photos: int):
        PlanSurveyError.__init__(
            self, f"flown coverage not certified: the {photos} photo(s) taken in the simulated "
                  f"flight leave {uncovered_area_m2:.3f} m² of the area unseen (fraction seen "
                  f"{fraction_seen:.6f})")
        self.uncovered_area_m2 = uncovered_area_m2
        self.fraction_seen = fraction_seen
        self.photos = photos


class PathNotCertified(PlanSurveyError):
    """The flown path of a mission could not be certified safe (exit code 3): the message
    names the UAV, the leg and what it meets."""

    exit_code = 3

    def __init__(self, description: str, unsafe_legs: int = 1):
        more = f" ({unsafe_legs - 1} more unsafe legs)" if unsafe_legs > 1 else ""
        super().__init__(f"flight path not certified safe: {description}{more}; "
                         f"nothing written")
        self.description = description
        self.unsafe_legs = unsafe_legs


class PassHeadingNotHeld(PlanSurveyError):
    """A fixed wing's written mission does not pass a vantage point straight on the heading
    its rectangle footprint was certified at (exit code 3): the message names the UAV, the
    vantage point and the heading error."""

    exit_code = 3

    def __init__(self, description: str):
        super().__init__(f"coverage not certified as flown: {description}; nothing written")
        self.description = description


class EnduranceExceeded(PlanSurveyError):
    """A vantage point (or a tour) cannot be flown within the usable endurance (exit code
    3): the message names it and the times."""

    exit_code = 3


class LinkError(PlanSurveyError):
    """A MAVLink link or upload failed. Exit code 4. ``vehicle`` names the UAV/URL."""

    exit_code = 4

    def __init__(self, vehicle: str, reason: str):
        super().__init__(f"{vehicle}: {reason}")
        self.vehicle = vehicle
        self.reason = reason
