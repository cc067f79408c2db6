"""The Table-1-shaped summary on handmade records with known answers."""

from __future__ import annotations

import io
import math

from rich.console import Console

from cpartnr.runner.records import MessageCounts, PlanningCycles, ResultRecord
from cpartnr.runner.summary import category_deltas, render, summarize, table_rows


def rec(
    episode: str,
    condition: str,
    success: bool,
    *,
    pc: float | None = None,
    steps: int = 100,
    cycles: tuple[int, int] = (10, 20),
    talk: int = 0,
    categories: tuple[str, ...] = ("spatial",),
    status: str = "ok",
    agents: str = "scripted",
) -> ResultRecord:
    return ResultRecord(
        run_id="r",
        episode_id=episode,
        scene_id="s",
        condition=condition,
        agents=agents,
        categories=list(categories),
        status=status,
        success=success,
        percent_complete=(1.0 if success else 0.0) if pc is None else pc,
        sim_steps=steps,
        planning_cycles=PlanningCycles(agent_0=cycles[0], agent_1=cycles[1]),
        messages=MessageCounts(attempted=talk),
        dialogue_length=talk,
    )


RECORDS = [
    rec("e1", "no_message", True, steps=100, cycles=(10, 20)),
    rec("e2", "no_message", False, pc=0.5, steps=300, cycles=(14, 22), categories=("temporal",)),
    rec("e1", "opaque", True, steps=200, cycles=(12, 20), talk=2),
    rec("e2", "opaque", True, steps=400, cycles=(16, 24), talk=5, categories=("temporal",)),
    rec("e3", "opaque", False, talk=0),
    rec("e4", "opaque", False, status="error"),
    rec("e1", "oracle", True, steps=50, cycles=(0, 0), agents="oracle"),
]


def test_rows_have_the_known_means() -> None:
    rows = {(r.agents, r.condition): r for r in summarize(RECORDS)}
    base = rows[("scripted", "no_message")]
    assert base.episodes == 2 and base.errors == 0
    assert base.sim_steps == 200.0 and base.success_rate == 0.5 and base.completion_rate == 0.75
    assert (base.cycles_robot, base.cycles_human) == (12.0, 21.0)
    assert base.comm_rate is None and base.dialogue_mean is None
    opaque = rows[("scripted", "opaque")]
    assert opaque.episodes == 3 and opaque.errors == 1  # the error is left out of every rate
    assert math.isclose(opaque.success_rate, 2 / 3)
    assert math.isclose(opaque.comm_rate or 0, 2 / 3)
    assert opaque.dialogue_mean == 3.5  # over the two episodes that talked: 2 and 5
    assert math.isclose(opaque.dialogue_sd or 0, math.sqrt(4.5))  # sample sd of (2, 5)


def test_rows_follow_the_paper_order_with_the_oracle_last() -> None:
    order = [(r.agents, r.condition) for r in summarize(RECORDS)]
    assert order == [("scripted", "no_message"), ("scripted", "opaque"), ("oracle", "best plan")]


def test_category_deltas_are_paired_against_no_message() -> None:
    deltas = category_deltas(RECORDS)
    # e3 has no no_message line: it is not paired. spatial: e1 1 vs 1; temporal: e2 1 vs 0.
    assert deltas[("scripted", "opaque")] == {"spatial": 0.0, "temporal": 1.0}
    assert ("oracle", "oracle") not in deltas


def test_cells_and_rendering() -> None:
    cells = table_rows(summarize(RECORDS))
    assert cells[1][:3] == ["scripted", "opaque", "3 (+1 err)"]
    assert cells[1][-1] == "3.50 ± 2.12"
    assert cells[0][-2:] == ["-", "-"]
    out = io.StringIO()
    render(RECORDS, Console(file=out, width=160))
    text = out.getvalue()
    assert "no_message" in text and "+1.000" in text and "oracle" in text
