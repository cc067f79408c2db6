"""The domain file: it parses, round-trips, and agrees with the step table and the simulator."""

from __future__ import annotations

from pathlib import Path

import pddl
from hypothesis import given
from hypothesis import strategies as st
from pddl.formatter import domain_to_string

from cpartnr.planning import DomainModel
from cpartnr.planning.domain import domain_path
from cpartnr.planning.steps import KINDS, walk_steps
from cpartnr.sim import skills
from cpartnr.sim.skills_state import IN_PLACE


def test_the_pddl_package_parses_the_domain_and_round_trips_it(tmp_path: Path) -> None:
    first = pddl.parse_domain(domain_path())
    written = tmp_path / "again.pddl"
    written.write_text(domain_to_string(first), encoding="utf-8")
    again = pddl.parse_domain(written)
    assert again == first
    assert domain_to_string(again) == domain_to_string(first)
    assert first.name == "cpartnr"
    assert {str(r) for r in first.requirements} >= {":typing", ":action-costs"}


def test_every_domain_action_has_a_step_kind_with_well_typed_arguments(
    domain: DomainModel,
) -> None:
    assert set(domain.schemas) == set(KINDS)
    for name, schema in domain.schemas.items():
        kind = KINDS[name]
        assert schema.types[0] == "agent", name
        target = "furniture" if kind.effect in ("open", "close", "navigate") else "item"
        assert schema.types[kind.obj] == target, name
        if kind.furniture is not None:
            assert schema.types[kind.furniture] == "furniture", name
        for index in (kind.ref, kind.source):
            if index is not None:
                assert schema.types[index] == "item", name
        if kind.effect == "place":
            assert schema.types[2] == "furniture", name


def test_domain_costs_are_the_simulator_durations(domain: DomainModel) -> None:
    assert "navigate" not in domain.costs
    for name, cost in domain.costs.items():
        assert cost == KINDS[name].steps, name
    for kind in KINDS.values():
        if kind.effect != "navigate":
            assert kind.steps == IN_PLACE[kind.tool].steps, kind.tool


@given(st.floats(min_value=0.0, max_value=80.0, allow_nan=False))
def test_walking_time_is_the_simulators(metres: float) -> None:
    assert walk_steps(metres) == skills.walk_steps(metres)


def test_the_state_skills_need_the_state_skills_capability() -> None:
    text = domain_path().read_text(encoding="utf-8")
    domain = pddl.parse_domain(domain_path())
    for action in domain.actions:
        needs = "(state-skills ?a)" in str(action.precondition)
        assert needs == (KINDS[action.name].effect == "state"), action.name
    assert "(:functions" in text and "(nav-cost ?from - location ?to - furniture)" in text
