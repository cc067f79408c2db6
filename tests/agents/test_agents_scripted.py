"""The scripted agents: subgoals from evaluations, messages, feedback reactions, episodes."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpartnr.agents.policy.comm import (
    CommPolicy,
    Feedback,
    claim_text,
    location_text,
    missing_text,
    parse_notes,
    placed_text,
    read_feedback,
    request_text,
    split_message_line,
    state_text,
)
from cpartnr.agents.policy.goals import compile_goals
from cpartnr.agents.registry import make
from cpartnr.agents.script import ScriptAgent
from cpartnr.agents.scripted import HUMAN_SEARCH_ROOMS, ScriptedAgent, make_scripted
from cpartnr.errors import CpartnrError
from cpartnr.protocol.actions import MESSAGE_TOOL
from cpartnr.protocol.agent import HUMAN, ROBOT
from cpartnr.protocol.tools import MessageFeedback
from cpartnr.scene.models import Scene
from cpartnr.sim.channel import MODES, REASONS, Delivery, feedback_kind, feedback_text
from cpartnr.sim.config import CONDITIONS, SimConfig
from cpartnr.sim.engine import EpisodeOutcome, play_episode
from cpartnr.sim.tools import SPEC_BY_NAME
from cpartnr.tasks.models import Episode, Evaluation

PACKAGE = Path(__file__).resolve().parents[2] / "cpartnr"


@pytest.fixture
def scene(tiny_scene: Scene) -> Scene:
    return tiny_scene


@pytest.fixture
def episodes(tiny_episodes: dict[str, Episode]) -> dict[str, Episode]:
    return tiny_episodes


def play(
    scene: Scene, episode: Episode, condition: str, human: object = None, **options: object
) -> EpisodeOutcome:
    agents = {ROBOT: make_scripted(ROBOT), HUMAN: human or make_scripted(HUMAN)}
    config = SimConfig(condition=condition, **options)  # type: ignore[arg-type]
    return play_episode(scene, episode, agents, config)  # type: ignore[arg-type]


def actions_of(outcome: EpisodeOutcome, agent: str) -> list[str]:
    return [a.action for a in outcome.actions if a.agent == agent]


def evaluation(props: list[dict[str, object]], constraints: list[dict[str, object]]) -> Evaluation:
    return Evaluation.model_validate({"propositions": props, "constraints": constraints})


ON = "is_on_top"


def on_top(obj: str, *recs: str) -> dict[str, object]:
    return {"function": ON, "args": {"object_handles": [obj], "receptacle_handles": list(recs)}}


# --- subgoals ---------------------------------------------------------------------------


def test_temporal_order_is_respected_and_ties_keep_index_order(scene: Scene) -> None:
    ev = evaluation(
        [on_top("cup_0", "table_5"), on_top("book_2", "shelf_4"), on_top("vase_5", "bed_7")],
        [{"type": "TemporalConstraint", "args": {"dag_edges": [[2, 0], [2, 1]]}}],
    )
    goals = compile_goals(ev, scene)
    assert goals.order == (2, 0, 1)
    assert goals.goals[0].after == (2,) and goals.goals[1].after == (2,)
    assert goals.has_successors(2) and not goals.has_successors(0)


def test_next_to_is_folded_into_the_placement_after_the_reference(scene: Scene) -> None:
    ev = evaluation(
        [
            on_top("cup_0", "table_5"),
            on_top("book_2", "table_5"),
            {
                "function": "is_next_to",
                "args": {"entity_handles_a": ["cup_0"], "entity_handles_b": ["book_2"]},
            },
        ],
        [],
    )
    goals = compile_goals(ev, scene)
    assert goals.goals[0].refs_of("cup_0") == ("book_2",)
    assert goals.goals[1].refs_of("book_2") == ()
    # book first (the reference), then the cup beside it, then the next-to itself
    assert goals.order == (1, 0, 2)


def test_same_and_different_arg_constraints_fix_receptacles(scene: Scene) -> None:
    same = evaluation(
        [on_top("cup_0", "sofa_6", "table_5"), on_top("book_2", "table_5", "sofa_6")],
        [
            {
                "type": "SameArgConstraint",
                "args": {"proposition_indices": [0, 1], "arg_names": ["receptacle_handles"]},
            }
        ],
    )
    goals = compile_goals(same, scene)
    assert goals.goals[0].targets == goals.goals[1].targets == ("sofa_6",)
    different = evaluation(
        [on_top("cup_0", "sofa_6", "table_5"), on_top("book_2", "sofa_6", "table_5")],
        [
            {
                "type": "DifferentArgConstraint",
                "args": {"proposition_indices": [0, 1], "arg_names": ["receptacle_handles"]},
            }
        ],
    )
    goals = compile_goals(different, scene)
    assert goals.goals[0].targets == ("sofa_6",) and goals.goals[1].targets == ("table_5",)


def test_state_subgoals_name_the_human_skill(scene: Scene) -> None:
    ev = evaluation(
        [
            {"function": f, "args": {"object_handles": ["lamp_3"]}}
            for f in ("is_clean", "is_filled", "is_powered_on", "is_powered_off", "is_dirty")
        ],
        [],
    )
    skills = [g.skill for g in compile_goals(ev, scene).goals]
    assert skills == ["Clean", "Fill", "PowerOn", "PowerOff", None]
    assert all(g.human_only for g in compile_goals(ev, scene).goals)


# --- messages and feedback --------------------------------------------------------------


def test_every_sentence_parses_back() -> None:
    text = " ".join(
        [
            claim_text("cup_0"),
            placed_text("cup_0", "on", "table_5", "book_2"),
            placed_text("plate_1", "within", "cabinet_2", None),
            state_text("PowerOn", "lamp_3"),
            request_text("Clean", "cup_0", "counter_0"),
            missing_text("vase_5"),
            "I am finished.",
            location_text("hallway_1"),
        ]
    )
    notes = parse_notes(text)
    assert [n.kind for n in notes] == [
        "claim", "placed", "placed", "state", "request", "missing", "finished", "location",
    ]  # fmt: skip
    assert notes[1].ref == "book_2" and notes[2].relation == "within"
    assert notes[3].skill == "PowerOn" and notes[4].furniture == "counter_0"
    assert notes[7].room == "hallway_1"


def test_message_lines_split_into_sender_and_text() -> None:
    assert split_message_line('Message from Agent_0: "I am taking cup_0."') == (
        "agent_0",
        "I am taking cup_0.",
    )
    assert split_message_line("Successful execution!") is None
    # the original's receiver line (the default preset): integer uid, no quotes
    assert split_message_line('Message from Agent 1: I said "hi"') == ("agent_1", 'I said "hi"')


@pytest.mark.parametrize("preset", ["paper", "original"])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("reason", REASONS)
def test_feedback_kinds_of_both_presets_are_read(preset: str, mode: str, reason: str) -> None:
    delivery = Delivery(reason == "delivered", reason, HUMAN, "hallway_1", 8.31, "hi")  # type: ignore[arg-type]
    got = read_feedback(feedback_kind(mode, delivery, preset=preset))
    text = feedback_text(mode, delivery, range_m=7.0, preset=preset)
    # What the text says, read by hand: the feedback kind must say exactly that.
    if reason == "empty":
        assert got == Feedback(False)
    elif mode == "opaque":
        assert got == Feedback(None)
    elif reason == "delivered":
        assert got == Feedback(True)
    else:
        done = reason == "partner_done" and ("done" in text.lower())
        room = "hallway_1" if "hallway_1" in text else None
        assert got == Feedback(False, partner_done=done, partner_room=room)
    if preset == "original" and mode == "causal":
        assert not got.partner_done  # its causal text is one reason for every failure


@pytest.mark.parametrize("preset", ["paper", "original"])
def test_opaque_feedback_kind_never_reveals_delivery(preset: str) -> None:
    kinds = {
        feedback_kind(
            "opaque", Delivery(r == "delivered", r, HUMAN, "hallway_1", 1.0, "hi"), preset=preset
        )
        for r in REASONS
        if r != "empty"
    }
    assert kinds == {MessageFeedback("message_unconfirmed")}


def test_reaction_per_mode_and_retry_budget() -> None:
    policy = CommPolicy(binary_retries=2, causal_retries=1, traceable_retries=1)
    failed = Feedback(False)
    traced = Feedback(False, partner_room="hallway_1")
    assert policy.reaction("opaque", Feedback(None), 0) == "none"
    assert policy.reaction("binary", failed, 0) == "wait"
    assert policy.reaction("binary", failed, 2) == "none"
    assert policy.reaction("causal", failed, 0) == "walk_last_seen"
    assert policy.reaction("causal", Feedback(False, partner_done=True), 0) == "none"
    assert policy.reaction("traceable", traced, 0) == "walk_room"
    assert policy.reaction("traceable", traced, 1) == "none"
    assert policy.reaction("binary", Feedback(True), 0) == "none"


# --- the factory ------------------------------------------------------------------------


def test_factory_takes_comm_fields_and_rejects_unknown_options() -> None:
    agent = make("scripted", ROBOT, binary_retries=5, seed=3)
    assert isinstance(agent, ScriptedAgent) and agent.comm.binary_retries == 5
    assert agent.search_rooms is None
    assert make_scripted(HUMAN).search_rooms == HUMAN_SEARCH_ROOMS
    with pytest.raises(CpartnrError, match="unknown scripted agent option"):
        make_scripted(ROBOT, speed=3)


def test_policy_never_imports_the_simulator_or_the_true_state() -> None:
    files = [
        PACKAGE / "agents" / "scripted.py",
        *sorted((PACKAGE / "agents" / "policy").glob("*.py")),
    ]
    for file in files:
        tree = ast.parse(file.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                module = node.module or ""
                assert not module.startswith("cpartnr.sim"), (file, module)
                assert module != "cpartnr.tasks.state", (file, module)


# --- whole episodes ---------------------------------------------------------------------


@pytest.mark.parametrize("condition", CONDITIONS)
def test_every_tiny_episode_succeeds_in_every_condition(
    scene: Scene, episodes: dict[str, Episode], condition: str
) -> None:
    for episode in episodes.values():
        outcome = play(scene, episode, condition)
        assert outcome.metrics.success, (episode.episode_id, condition)
        assert not outcome.metrics.truncated


def test_the_same_episode_gives_the_same_actions(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    for condition in ("no_message", "traceable"):
        first = play(scene, episodes["tiny_temporal"], condition)
        second = play(scene, episodes["tiny_temporal"], condition)
        assert [a.to_dict() for a in first.actions] == [a.to_dict() for a in second.actions]


def test_robot_leaves_the_cleaning_to_the_human(scene: Scene, episodes: dict[str, Episode]) -> None:
    outcome = play(scene, episodes["tiny_clean"], "opaque")
    robot = actions_of(outcome, ROBOT)
    assert not any(a.startswith(("Clean", "Fill", "PowerOn")) for a in robot)
    assert any(a.startswith("Clean[cup_0]") for a in actions_of(outcome, HUMAN))
    assert outcome.metrics.robot_share == 0.0


def test_without_a_channel_the_human_checks_the_goal_before_it_stops(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    outcome = play(scene, episodes["tiny_move"], "no_message")
    assert not any(a.startswith(MESSAGE_TOOL) for a in actions_of(outcome, ROBOT))
    # The robot moved the cup; the human saw it on the table with its own eyes before Done.
    seen = outcome.world_graphs[HUMAN].objects["cup_0"]
    assert seen.furniture == "table_5"
    assert actions_of(outcome, HUMAN)[-1] == "Done[]"


def test_a_delivered_finish_lets_the_human_stop_without_looking(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    # Both look at the start: the robot knows the cup at once and tells before it moves it.
    silent = play(scene, episodes["tiny_move"], "no_message", look_at_start=True)
    told = play(scene, episodes["tiny_move"], "causal", look_at_start=True)
    assert told.metrics.planning_cycles[HUMAN] < silent.metrics.planning_cycles[HUMAN]


# --- each feedback mode changes what the robot does when the partner is out of range -----


def robot_after_failed_request(scene: Scene, episode: Episode, condition: str) -> list[str]:
    """The robot's actions when its first message cannot reach a human who stays put.

    In tiny_clean the robot starts in the kitchen, sees the dirty cup and asks the human,
    who waits in the living room 10 m away (out of range); the human never moves. The robot
    looks at the start, so that the request is its first action.
    """
    human = ScriptAgent(HUMAN, ["Wait[]"] * 6)
    outcome = play(scene, episode, condition, human=human, look_at_start=True)
    return actions_of(outcome, ROBOT)


def test_opaque_carries_on(scene: Scene, episodes: dict[str, Episode]) -> None:
    robot = robot_after_failed_request(scene, episodes["tiny_clean"], "opaque")
    assert robot[0].startswith(MESSAGE_TOOL) and robot[1:] == ["Done[]"]


def test_binary_waits_and_retries(scene: Scene, episodes: dict[str, Episode]) -> None:
    robot = robot_after_failed_request(scene, episodes["tiny_clean"], "binary")
    send = robot[0]
    retries = CommPolicy().binary_retries
    assert robot == [send] + ["Wait[]", send] * retries + ["Done[]"]


def test_causal_walks_to_where_the_partner_may_be_and_retries(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    robot = robot_after_failed_request(scene, episodes["tiny_clean"], "causal")
    send = robot[0]
    # Never heard of the human: the most central room (the hallway) is the best guess,
    # and from there the living room is within range.
    assert robot == [send, "Navigate[hallway_1]", send, "Done[]"]


def test_traceable_walks_to_the_reported_room_and_retries(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    robot = robot_after_failed_request(scene, episodes["tiny_clean"], "traceable")
    send = robot[0]
    assert robot == [send, "Navigate[living_room_1]", send, "Done[]"]


def test_no_message_sends_nothing(scene: Scene, episodes: dict[str, Episode]) -> None:
    robot = robot_after_failed_request(scene, episodes["tiny_clean"], "no_message")
    assert robot == ["Done[]"]


# --- properties of the message grammar ---------------------------------------------------

NAMES = st.from_regex(r"[a-z][a-z0-9_]{0,12}_[0-9]{1,2}", fullmatch=True)


@settings(max_examples=200, deadline=None)
@given(
    obj=NAMES, furniture=NAMES, ref=st.none() | NAMES, relation=st.sampled_from(["on", "within"])
)
def test_placements_round_trip(obj: str, furniture: str, ref: str | None, relation: str) -> None:
    (note,) = parse_notes(placed_text(obj, relation, furniture, ref))
    assert (note.kind, note.obj, note.furniture, note.relation) == (
        "placed",
        obj,
        furniture,
        relation,
    )
    assert note.ref == (ref or "")


@settings(max_examples=300, deadline=None)
@given(text=st.text(max_size=300))
def test_any_text_parses_without_raising(text: str) -> None:
    parse_notes(text)
    split_message_line(text)


def test_a_detour_does_not_lose_a_planned_exploration(
    scene: Scene, episodes: dict[str, Episode]
) -> None:
    from cpartnr.agents.policy.robot import RobotPolicy
    from cpartnr.protocol.actions import Action
    from cpartnr.protocol.agent import EpisodeView, Observation
    from cpartnr.scene.geometry import Geometry
    from cpartnr.scene.worldgraph import WorldGraph

    episode = episodes["tiny_move"]
    view = EpisodeView(
        episode.episode_id, ROBOT, episode.instruction, episode.evaluation,
        tuple(SPEC_BY_NAME[n] for n in ("Explore", "Navigate", MESSAGE_TOOL, "Wait", "Done")),
        "causal", scene, Geometry(scene),
    )  # fmt: skip
    policy = RobotPolicy(view, CommPolicy())
    world = WorldGraph.from_scene(scene, ROBOT)

    def obs(last: Action | None, result: str, told: MessageFeedback | None = None) -> Observation:
        return Observation(
            ROBOT, 0, result, (), result, world, last, True, False, "kitchen_1", None, told
        )

    # The cup is unseen, so the plan is to explore the kitchen; it waits behind a message
    # that then fails. The causal detour replaces the plan: the kitchen must still count
    # as unexplored, and be explored once the message is through.
    policy.outbox.append("I am finished.")
    send = policy.decide(obs(None, ""))
    assert send.tool == MESSAGE_TOOL and list(policy.queue) == [Action.call("Explore", "kitchen_1")]
    failed = "Message failed (partner not in the same room or beyond 7.0m range)."
    detour = policy.decide(obs(send, failed, MessageFeedback("out_of_range")))
    assert detour.tool == "Navigate"
    assert "kitchen_1" not in policy.explorer.explored
    resend = policy.decide(obs(detour, "Successful execution!"))
    assert resend == send
    explore = policy.decide(obs(resend, "Message delivered.", MessageFeedback("message_delivered")))
    assert explore.tool == "Explore" and explore.args[0] in policy.explorer.explored


def _resends_after_failure(out: EpisodeOutcome) -> list[str]:
    """Texts of failed sends that the sender sent again after a detour."""
    again = []
    for i, first in enumerate(out.messages):
        later = out.messages[i + 1 :]
        if not first.delivered_to and any(
            m.sender == first.sender and m.text == first.text for m in later
        ):
            again.append(first.text)
    return again


@pytest.mark.parametrize("preset", ["paper", "original"])
def test_the_comm_policy_reacts_to_kinds_in_every_wording(
    tiny_scene: Scene, tiny_episodes: dict[str, Episode], preset: str
) -> None:
    # Same room only: the robot's messages from the kitchen fail (a send takes no step, so
    # the Wait starts at the failed send's step; both look at the start, so that the robot's
    # request is its first action), in the original's wording
    # "Message send failed" as in the paper's "Message failed.". Binary retries after a Wait.
    config = SimConfig(
        condition="binary", same_room_only=True, feedback_preset=preset, look_at_start=True
    )
    agents = {a: make_scripted(a, retry_claims=True) for a in (ROBOT, HUMAN)}
    out = play_episode(tiny_scene, tiny_episodes["tiny_clean"], agents, config)
    failed = [m for m in out.messages if not m.delivered_to]
    assert failed and all("fail" in m.feedback for m in failed)
    resent = _resends_after_failure(out)
    assert resent
    waited = [
        a for a in out.actions
        if a.agent == failed[0].sender and a.action == "Wait[]" and a.start_step >= failed[0].step
    ]  # fmt: skip
    assert waited


def test_opaque_feedback_is_never_retried_in_the_original_wording(
    tiny_scene: Scene, tiny_episodes: dict[str, Episode]
) -> None:
    config = SimConfig(
        condition="opaque", same_room_only=True, feedback_preset="original", look_at_start=True
    )
    agents = {a: make_scripted(a, retry_claims=True) for a in (ROBOT, HUMAN)}
    out = play_episode(tiny_scene, tiny_episodes["tiny_clean"], agents, config)
    assert any(not m.delivered_to for m in out.messages)
    assert _resends_after_failure(out) == []
