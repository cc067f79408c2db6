"""The timeline of a log written by the real engine (cpartnr.sim), not a handmade one."""

from __future__ import annotations

from pathlib import Path

from cpartnr.agents.script import ScriptAgent
from cpartnr.report import build_report
from cpartnr.report.load import events_path, read_events
from cpartnr.report.timeline import build_timeline
from cpartnr.scene.models import load_scene
from cpartnr.sim.config import SimConfig
from cpartnr.sim.engine import play_episode
from cpartnr.sim.outcome import EpisodeOutcome
from cpartnr.tasks.models import load_episodes
from tests.report.synthetic import agent_record, write_records

DATA = Path(__file__).resolve().parents[1] / "data"
ROBOT = [
    "Navigate[counter_0]",
    "Wait[]",
    "SendMessageTool[the cup is <here> & clean]",
    "Pick[cup_0]",
    "Navigate[table_5]",
    "Place[cup_0, on, table_5, None, None]",
]
HUMAN = ["SendMessageTool[where are you?]", "Navigate[sink_1]", "Done[]"]


def _play(latency: int) -> EpisodeOutcome:
    scene = load_scene(DATA / "tiny_scene.json")
    episode = next(
        e for e in load_episodes(DATA / "tiny_episodes.jsonl") if e.episode_id == "tiny_move"
    )
    agents = {"agent_0": ScriptAgent("agent_0", ROBOT), "agent_1": ScriptAgent("agent_1", HUMAN)}
    config = SimConfig(condition="causal", range=3.0, latency=latency)
    outcome = play_episode(scene, episode, agents, config)
    return outcome


def test_engine_log_gives_the_engine_actions_and_messages(tmp_path: Path) -> None:
    outcome = _play(latency=4)
    run = write_records(
        tmp_path / "r", [agent_record(0, "causal").model_copy(update={"episode_id": "tiny_move"})]
    )
    path = events_path(run, "causal", "tiny_move")
    path.parent.mkdir(parents=True)
    outcome.events.write_jsonl(path)

    tl = build_timeline(read_events(path), "tiny_move", "causal")
    actions = outcome.actions
    engine = sorted(
        (a.agent, a.action, a.start_step, a.end_step) for a in actions if a.action != "Done[]"
    )
    assert (
        sorted((b.agent, b.action, b.start, b.end) for b in tl.bars if b.tool != "Done") == engine
    )
    # The engine stretches a woken Done[] to its wake step; the timeline marks both ends.
    done = next(a for a in actions if a.agent == "agent_1" and a.action == "Done[]")
    marks = [(m.kind, m.step) for m in tl.marks if m.agent == "agent_1"]
    assert marks[:2] == [("done", done.start_step), ("woken", done.end_step)]
    sent = [
        (m.sender, m.step, m.text, [a.recipient for a in m.arrows if a.delivered])
        for m in tl.messages
    ]
    engine_msgs = [(m.sender, m.step, m.text, m.delivered_to) for m in outcome.messages]
    assert sent == engine_msgs
    delivered = [a for m in tl.messages for a in m.arrows if a.delivered]
    lost = [a for m in tl.messages for a in m.arrows if not a.delivered]
    assert len(delivered) == 1 and len(lost) == 1 and lost[0].reason == "out_of_range"
    robot_msg = next(m for m in tl.messages if m.sender == "agent_0")
    assert delivered[0].end == robot_msg.step + 4  # the latency moves the arrow's head
    assert tl.end_step == outcome.metrics.sim_steps

    html = build_report(run, episode="tiny_move", paper=False).read_text()
    assert "the cup is &lt;here&gt; &amp; clean" in html
    assert "delivered to agent_1 at step" in html and "lost for agent_0 (out_of_range)" in html
