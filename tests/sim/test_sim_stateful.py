"""Random action sequences for both agents, with the world's laws checked after every step.

After every state change, look and decision (the engine's probe) the test checks: every
object is in exactly one place, a gripper holds at most one object, time never goes back,
and a world graph holds only objects its agent could have seen (computed here, apart from
the engine) or, for the robot with ``robot_sees_human``, that the human could have seen.
At the end the engine's incremental evaluation must equal a from-scratch evaluation of
every state the episode went through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpartnr.agents.script import ScriptAgent
from cpartnr.rules import FAILURE_PREFIX
from cpartnr.scene.models import Scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import play_episode
from cpartnr.sim.runtime import Runtime, SceneGeometry
from cpartnr.tasks.evaluation import evaluate_states
from cpartnr.tasks.models import Episode
from cpartnr.tasks.state import WorldState

OBJECTS = ("cup_0", "plate_1", "book_2", "lamp_3", "apple_4", "vase_5")
FURNITURE = (
    "counter_0",
    "sink_1",
    "cabinet_2",
    "fridge_3",
    "shelf_4",
    "table_5",
    "sofa_6",
    "bed_7",
    "chest_of_drawers_8",
    "floor_kitchen_1",
    "floor_living_room_1",
)
ROOMS = ("kitchen_1", "hallway_1", "living_room_1", "bedroom_1")
ARTICULATED = ("cabinet_2", "fridge_3", "chest_of_drawers_8")


def _vocabulary() -> list[str]:
    out = [f"Navigate[{x}]" for x in ROOMS + FURNITURE + OBJECTS]
    out += [f"Explore[{r}]" for r in ROOMS]
    out += [f"Pick[{o}]" for o in OBJECTS]
    out += [
        f"Place[{o}, {rel}, {f}, None, None]"
        for o in OBJECTS
        for rel in ("on", "within")
        for f in FURNITURE
    ]
    out += [
        f"Place[{o}, on, {f}, next_to, {r}]"
        for o in OBJECTS[:3]
        for f in ("table_5", "counter_0")
        for r in OBJECTS[:3]
    ]
    out += [
        f"Rearrange[{o}, on, {f}, None, None]"
        for o in OBJECTS
        for f in ("table_5", "shelf_4", "sink_1")
    ]
    out += [f"{t}[{f}]" for t in ("Open", "Close") for f in ARTICULATED]
    out += [f"{t}[{o}]" for t in ("Clean", "Fill", "Pour", "PowerOn", "PowerOff") for o in OBJECTS]
    out += [
        "Wait[]",
        "SendMessageTool[hello]",
        "SendMessageTool[]",
        "Done[]",
        "Fly[x]",
        "Navigate counter_0",
    ]
    return out


VOCABULARY = _vocabulary()
script = st.lists(st.sampled_from(VOCABULARY), max_size=7)
configs = st.builds(
    SimConfig,
    condition=st.sampled_from(["no_message", "opaque", "binary", "causal", "traceable"]),
    range=st.sampled_from([0.0, 3.0, 7.0, math.inf]),
    wake_up=st.booleans(),
    view_radius=st.sampled_from([1.0, 4.0, 20.0]),
    robot_sees_human=st.booleans(),
    place_checks_open=st.booleans(),
    interrupt_on_message=st.booleans(),
    latency=st.sampled_from([0, 5]),
    seed=st.integers(0, 3),
)


@dataclass
class Laws:
    """The test's own bookkeeping, fed by the engine's probe."""

    scene: Scene
    geo: SceneGeometry
    config: SimConfig
    last_step: int = 0
    seen: dict[str, set[str]] = field(default_factory=lambda: {"agent_0": set(), "agent_1": set()})
    states: list[tuple[int, WorldState, str | None]] = field(default_factory=list)

    def __call__(self, kind: str, rt: Runtime, agent: str) -> None:
        assert rt.now >= self.last_step, "time went back"
        self.last_step = rt.now
        if kind == "change":
            self.states.append((rt.now, rt.state.copy(), agent))
        if kind == "look":
            self.seen[agent] |= self._could_see(rt, agent)
        self._check_places(rt)
        self._check_graphs(rt)

    def _could_see(self, rt: Runtime, agent: str) -> set[str]:
        """Over-approximation: at a door point the agent may look into either room."""
        point = rt.position(agent)
        rooms = {r.id for r in self.scene.rooms if r.contains(*point)}
        out = set()
        for obj in OBJECTS:
            holder = rt.state.holder[obj]
            if holder == agent:
                out.add(obj)
                continue
            where = (
                rt.position(holder) if holder else self.geo.furniture_point[rt.state.furniture[obj]]
            )
            room = rt.room(holder) if holder else self.geo.furniture_room[rt.state.furniture[obj]]
            hidden = (
                holder is None
                and rt.state.relation[obj] == "within"
                and rt.state.is_open.get(rt.state.furniture[obj]) is False
            )
            if (
                room in rooms
                and math.dist(point, where) <= self.config.perception.view_radius + 1e-9
                and not hidden
            ):
                out.add(obj)
        return out

    def _check_places(self, rt: Runtime) -> None:
        st_ = rt.state
        for obj in OBJECTS:
            placed = st_.furniture[obj] is not None
            assert placed == (st_.relation[obj] is not None)
            assert placed != (st_.holder[obj] is not None), (
                f"{obj} is in {'two' if placed else 'no'} places"
            )
            if placed:
                assert st_.furniture[obj] in self.geo.furniture_point
        for agent in ("agent_0", "agent_1"):
            held = [o for o in OBJECTS if st_.holder[o] == agent]
            assert len(held) <= 1, f"{agent} holds {held}"
            assert rt.held[agent] == (held[0] if held else None)

    def _check_graphs(self, rt: Runtime) -> None:
        robot_may = set(self.seen["agent_0"])
        if self.config.perception.robot_sees_human:
            robot_may |= self.seen["agent_1"]
        assert set(rt.graphs["agent_0"].objects) <= robot_may
        assert set(rt.graphs["agent_1"].objects) <= self.seen["agent_1"]


@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    robot=script,
    human=script,
    config=configs,
    episode_index=st.integers(0, 5),
    human_plays=st.booleans(),
)
def test_random_episodes_obey_the_laws(
    tiny_scene, tiny_episodes, tiny_geometry, robot, human, config, episode_index, human_plays
):
    episode: Episode = list(tiny_episodes.values())[episode_index]
    laws = Laws(tiny_scene, tiny_geometry, config)
    laws.states.append((0, WorldState.initial(tiny_scene, episode), None))
    agents = {"agent_0": ScriptAgent("agent_0", robot)}
    if human_plays:
        agents["agent_1"] = ScriptAgent("agent_1", human)
    out = play_episode(tiny_scene, episode, agents, config, geometry=tiny_geometry, probe=laws)

    steps = [e.step for e in out.events]
    assert steps == sorted(steps), "the event log goes back in time"
    for a in out.actions:
        # A call failure, a parse error, a send and Done take no step; every other at least one.
        instant = (
            a.action == "Done[]"
            or a.action.startswith("SendMessageTool[")
            or (not a.success and not a.result.startswith(FAILURE_PREFIX))
        )
        assert a.end_step >= a.start_step + (0 if instant else 1), a
    scratch = evaluate_states(episode, laws.states)
    assert out.metrics.percent_complete == scratch.percent_complete
    assert out.metrics.success == scratch.success
    assert out.metrics.robot_share == scratch.robot_share
    firsts = {(e.index, e.step) for e in out.events if e.kind == "proposition_satisfied"}
    assert firsts == {(i, s) for i, s in enumerate(scratch.first_satisfied) if s is not None}
    assert out.metrics.sim_steps <= config.limits.step_limit
    assert out.metrics.planning_cycles["agent_0"] <= len(robot) + 1 + out.metrics.wake_ups
