"""The original's rules that the fidelity pass made the default, and the quirks beside them.

Each test pins one rule of docs/semantics.md on a handmade episode in the tiny house
(see test_sim_skills.py for its map) or a corridor house.
"""

from __future__ import annotations

from cpartnr.rules import FAILURE_PREFIX, NOT_IN_GRAPH, SKILLS, SUCCESS, walk_steps
from cpartnr.scene.models import Scene
from cpartnr.scene.worldgraph import ObjectBelief, WorldGraph
from cpartnr.sim.config import QUIRKS, SimConfig
from cpartnr.tasks.models import Episode, Evaluation

FAIL = FAILURE_PREFIX
HELD_BY_OTHER = SKILLS["Navigate"].reason("held_by_other").text


def _span(out, agent: str, i: int) -> int:
    action = [a for a in out.actions if a.agent == agent][i]
    return action.end_step - action.start_step


# --- perception -------------------------------------------------------------------------


def test_the_first_decision_sees_no_objects(play, results_of):
    # The cup is 1.8 m away, but no agent looks before the first step.
    out = play(
        ["Pick[cup_0]", "Fly[x]", "Pick[cup_0]", "Wait[]", "Pick[cup_0]"], look_at_start=False
    )
    assert results_of(out, "agent_0")[:5] == [
        NOT_IN_GRAPH.reason(name="cup_0").text,
        'Tool "Fly" not found',
        NOT_IN_GRAPH.reason(name="cup_0").text,  # call failures take no step: still step 0
        SUCCESS,
        SUCCESS,  # the decision after the Wait looks
    ]
    assert [a.end_step for a in out.actions if a.agent == "agent_0"][:3] == [0, 0, 0]
    out = play(["Pick[cup_0]"], look_at_start=True)
    assert results_of(out, "agent_0")[0] == SUCCESS


def test_a_walk_looks_on_its_way_after_step_0(play, results_of):
    out = play(["Navigate[table_5]"], ["Done[]"], look_at_start=False, robot_sees_human=False)
    # Entering the hallway and the living room: it saw the book and the vase, not the cup.
    assert set(out.world_graphs["agent_0"].objects) == {"book_2", "vase_5"}


def test_world_text_has_the_original_layout(tiny_scene: Scene, corridor):
    graph = WorldGraph.from_scene(tiny_scene, "agent_0")
    assert graph.to_text() == (
        "Furniture:\n"
        "kitchen_1: floor_kitchen_1, counter_0, sink_1, cabinet_2, fridge_3\n"
        "hallway_1: floor_hallway_1, shelf_4\n"
        "living_room_1: floor_living_room_1, table_5, sofa_6\n"
        "bedroom_1: floor_bedroom_1, bed_7, chest_of_drawers_8\n"
        "\n"
        "The following furnitures have a faucet: sink_1\n"
        "Objects:\n"
        "No objects found yet"
    )
    graph.objects["vase_5"] = ObjectBelief("vase", "sofa_6", "on")
    graph.objects["book_2"] = ObjectBelief("book", held_by="agent_1")
    assert graph.to_text().endswith(
        "Objects:\nvase_5: sofa_6 in living_room_1\nbook_2: held by the other agent"
    )  # discovery order, not sorted
    scene, _ = corridor(2)
    assert "\n\nThe following furnitures have a faucet: \nObjects:\n" in (
        WorldGraph.from_scene(scene, "agent_0").to_text()
    )


# --- skills -----------------------------------------------------------------------------


def test_explore_visits_the_floor_first_and_ends_at_the_last_furniture(play):
    out = play(["Explore[kitchen_1]", "Navigate[fridge_3]"], robot_sees_human=False)
    assert out.world_graphs["agent_0"].furniture_of_room["kitchen_1"][0] == "floor_kitchen_1"
    assert _span(out, "agent_0", 1) == walk_steps(0.0)  # it already stands at the fridge


def test_navigate_toward_an_object_the_partner_holds_fails_at_once(play, results_of):
    # The human takes the book at step 0; the robot, which learnt of it through the human's
    # eyes, heads for it at step 1 and fails on its first step.
    out = play(["Pick[counter_0]", "Navigate[book_2]"], ["Pick[book_2]", "Wait[]"])
    assert results_of(out, "agent_0")[1] == FAIL + HELD_BY_OTHER
    assert _span(out, "agent_0", 1) == 1


def test_rearrange_walks_have_no_navigate_limit(play, results_of, corridor):
    scene, episode = corridor(7, robot=(55.0, 2.0))
    # 54 m to the cup (658 steps, past Navigate's 600) + Pick + 10 m to table_1 + Place < 1,000.
    out = play(
        ["Rearrange[cup_0, on, table_1, None, None]", "Navigate[table_6]"],
        episode=episode,
        scene=scene,
        full_observability=True,
    )
    assert results_of(out, "agent_0")[0] == SUCCESS
    assert _span(out, "agent_0", 0) == walk_steps(54.0) + 2 + walk_steps(10.0) + 2
    assert results_of(out, "agent_0")[1] == FAIL + "Skill took too long to finish."  # 50 m


def test_open_and_close_name_a_target_that_is_not_furniture(play, results_of):
    out = play(["Open[cup_0]", "Close[kitchen_1]"])
    assert results_of(out, "agent_0")[:2] == [
        FAIL + "Failed to Open! You can't Open a cup_0.",
        FAIL + "Failed to Close! You can't Close a kitchen_1.",
    ]


# --- quirks -----------------------------------------------------------------------------


def test_quirks_are_off_by_default_and_all_turns_every_one_on():
    assert SimConfig().quirks.names == frozenset()
    assert SimConfig(quirks="all").quirks.names == frozenset(QUIRKS)
    assert SimConfig(quirks="wait_substring, place_any_held").quirks.names == {
        "wait_substring",
        "place_any_held",
    }
    assert SimConfig(quirks=["wait_substring"]).model_dump(mode="json")["quirks"] == [
        "wait_substring"
    ]


def test_quirk_place_any_held(play, results_of):
    human = ["Pick[book_2]", "Place[vase_5, on, table_5, None, None]"]
    out = play(human=human)
    assert (
        results_of(out, "agent_1")[1] == FAIL + "Failed to place! The agent is not holding vase_5."
    )
    out = play(human=human, quirks="place_any_held")
    # The original places whatever it holds, whatever object the call names.
    assert results_of(out, "agent_1")[1] == SUCCESS
    assert out.final_state.furniture["book_2"] == "table_5"
    assert out.final_state.furniture["vase_5"] == "sofa_6"


def test_quirk_wait_substring(play, episode_with, tiny_episodes):
    ep = episode_with(tiny_episodes["tiny_move"], human=(3.0, 3.0))
    out = play(["SendMessageTool[Wait for me]"], ["Wait[]"], episode=ep, condition="causal")
    assert [m.text for m in out.messages] == ["Wait for me"]
    out = play(["SendMessageTool[Wait for me]"], ["Wait[]"], episode=ep, quirks="wait_substring")
    # Any call that contains "Wait" is Wait[] in the original: nothing is sent.
    assert out.messages == []
    assert _span(out, "agent_0", 0) == SKILLS["Wait"].steps


def test_the_evaluation_quirks_reach_the_engine_s_evaluator() -> None:
    from cpartnr.sim.config import SimConfig

    plain = SimConfig().evaluation_rules
    shipped = SimConfig(quirks="all").evaluation_rules
    assert not (plain.samearg_char_sets or plain.unroll_index or plain.last_pair_result)
    assert shipped.samearg_char_sets and shipped.unroll_index and shipped.last_pair_result
    only = SimConfig(quirks="samearg_char_sets,place_any_held").evaluation_rules
    assert only.samearg_char_sets and not only.unroll_index


def test_a_quirk_of_the_evaluation_changes_the_engine_s_score(
    tiny_scene: Scene, tiny_episodes: dict[str, Episode]
) -> None:
    """SameArg on two objects already in place on different furniture at step 0.

    PARTNR's rule: the pivot is counter_0 (the first listed unit), so the book on table_5
    is invalid (0.5). With ``samearg_char_sets`` the two handles share characters, so
    nothing is invalid (1.0), as PARTNR's shipped code scores it.
    """
    from cpartnr.sim.config import SimConfig
    from cpartnr.sim.engine import play_episode

    base = tiny_episodes["tiny_move"]
    furniture = ["counter_0", "table_5"]
    props = [
        {"function": "is_on_top", "args": {"object_handles": [o], "receptacle_handles": furniture}}
        for o in ("cup_0", "book_2")
    ]
    same = {
        "type": "SameArgConstraint",
        "args": {"proposition_indices": [0, 1], "arg_names": ["receptacle_handles"] * 2},
    }
    evaluation = {"propositions": props, "dependencies": [], "constraints": [same]}
    episode = base.model_copy(update={"evaluation": Evaluation.model_validate(evaluation)})
    plain = play_episode(tiny_scene, episode, {}, SimConfig())
    shipped = play_episode(tiny_scene, episode, {}, SimConfig(quirks="samearg_char_sets"))
    assert plain.metrics.percent_complete == 0.5
    assert shipped.metrics.percent_complete == 1.0
