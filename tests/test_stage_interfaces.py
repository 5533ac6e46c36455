"""Each stage's strategies have the signature of the stage's interface (a typing.Protocol),
and the public API hands out the stages' own functions, not wrappers."""
from __future__ import annotations

import inspect

import pytest

import plan_survey
from plan_survey.mission.coverage import CoverageCertifier
from plan_survey.mission.coverage.flat import certify_flat
from plan_survey.mission.coverage.los import certify_los
from plan_survey.mission.tours import TourPlanner
from plan_survey.mission.tours.registry import available_planners
from plan_survey.mission.vantage import VantageGenerator
from plan_survey.mission.vantage.colouring import colouring_vantage_set
from plan_survey.mission.vantage.lattice import lattice_vantage_set
from plan_survey.models import FixedWing, Multirotor


def _conforms(fn, protocol) -> list[str]:
    """What ``fn`` lacks of the protocol's ``__call__``: its positional parameters in order
    (by name), and its keyword-only parameters (``fn`` may add optional ones of its own)."""
    want = list(inspect.signature(protocol.__call__).parameters.values())[1:]   # no self
    have = inspect.signature(fn).parameters
    names = list(have)
    problems = []
    positional = [p.name for p in want if p.kind is p.POSITIONAL_OR_KEYWORD]
    if names[:len(positional)] != positional:
        problems.append(f"positional {names[:len(positional)]} != {positional}")
    for p in want:
        if p.kind is p.KEYWORD_ONLY and (p.name not in have or have[p.name].default is p.empty):
            problems.append(f"keyword {p.name} with a default")
    for name, p in list(have.items())[len(positional):]:
        if p.default is p.empty and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) \
                and name not in {q.name for q in want}:
            problems.append(f"extra required parameter {name}")
    return problems


@pytest.mark.parametrize("vehicle", [Multirotor(), FixedWing()], ids=["multirotor", "fixed-wing"])
def test_every_registered_planner_is_a_tour_planner(vehicle):
    planners = available_planners(vehicle)
    assert planners
    for name, fn in planners.items():
        assert _conforms(fn, TourPlanner) == [], name


@pytest.mark.parametrize("fn", [lattice_vantage_set, colouring_vantage_set])
def test_vantage_generators_are_vantage_generators(fn):
    assert _conforms(fn, VantageGenerator) == []


@pytest.mark.parametrize("fn", [certify_flat, certify_los])
def test_certifiers_are_coverage_certifiers(fn):
    assert _conforms(fn, CoverageCertifier) == []


def test_a_wrong_signature_is_caught():
    def bad(points, home, vehicle, limits, extra, *, seed=0):
        return None
    assert _conforms(bad, TourPlanner) != []


@pytest.mark.parametrize("name", sorted(plan_survey._LAZY))
def test_public_api_names_are_the_stages_own_objects(name):
    obj = getattr(plan_survey, name)
    module = "plan_survey." + plan_survey._LAZY[name]
    assert getattr(obj, "__module__", None) == module, (name, obj)
    assert name in plan_survey.__all__ and name in dir(plan_survey)
