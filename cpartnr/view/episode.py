"""The data of one episode's view, as compact JSON-able values.

The house, and per condition the trajectories, messages, transcripts and propositions.
Everything here is plain data read from the run directory; the page only draws it.
Prompts of LLM calls are stored as a difference to the same agent's previous prompt
(``[kept prefix length, new suffix]``): successive prompts share most of their text, and
the page rebuilds each one when it is opened.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, TypeAlias

from cpartnr.protocol.actions import parse_react
from cpartnr.scene.models import Scene
from cpartnr.sim.events import (
    ActionEnded,
    ActionStarted,
    AgentDone,
    AgentWoken,
    EpisodeEnded,
    Event,
    LLMCall,
    MessageDelivered,
    MessageLost,
    MessageSent,
    ObservationEvent,
    Prompt,
    PropositionSatisfied,
)
from cpartnr.tasks.describe import describe_proposition
from cpartnr.tasks.models import Episode
from cpartnr.view.replay import replay
from cpartnr.view.source import RunSource

Entry: TypeAlias = dict[str, object]
"""One JSON object of the page's data (the page's own short keys)."""
Fate: TypeAlias = list[int | str]
"""A message's fate for one recipient: ``[delivered, step, reason]``."""
AGENTS = ("agent_0", "agent_1")
AGENT_NAMES = {"agent_0": "robot", "agent_1": "human"}


def _r(value: float) -> float:
    return round(value, 2)


def scene_data(scene: Scene) -> dict[str, Any]:
    """Rooms ``[id, type, x, y, w, d]``, doors ``[x, y]``, furniture ``[id, type, x, y, floor]``."""
    return {
        "id": scene.scene_id,
        "rooms": [[r.id, r.type, r.x, r.y, r.width, r.depth] for r in scene.rooms],
        "doors": [[d.x, d.y] for d in scene.doors],
        "furniture": [
            [f.id, f.type, _r(f.x), _r(f.y), 1 if f.is_floor else 0] for f in scene.all_furniture
        ],
    }


def _prompt_text(prompt: Prompt) -> str:
    if isinstance(prompt, str):
        return prompt
    parts = [f"[{m.get('role', '')}]\n{m.get('content', '')}" for m in prompt]
    return "\n\n".join(parts)


def _common_prefix(a: str, b: str) -> int:
    n = min(len(a), len(b))
    i = 0
    while i < n and a[i] == b[i]:
        i += 1
    return i


def _entry(ev: Event) -> tuple[str, Entry] | None:
    """The agent and transcript entry of one event (LLM calls aside), or None."""
    s = ev.step
    if isinstance(ev, ObservationEvent):
        return ev.agent, {"k": "obs", "s": s, "t": ev.text}
    if isinstance(ev, ActionStarted):
        return ev.agent, {"k": "act", "s": s, "a": ev.action, "d": ev.duration}
    if isinstance(ev, ActionEnded):
        return ev.agent, {"k": "end", "s": s, "a": ev.action, "r": ev.result, "ok": int(ev.success)}
    if isinstance(ev, MessageSent):
        return ev.sender, {"k": "msg", "s": s, "t": ev.text, "f": ev.feedback, "why": ev.reason}
    if isinstance(ev, MessageDelivered):
        return ev.recipient, {"k": "recv", "s": s, "from": ev.sender, "t": ev.text}
    if isinstance(ev, AgentDone):
        return ev.agent, {"k": "done", "s": s, "why": ev.reason}
    if isinstance(ev, AgentWoken):
        return ev.agent, {"k": "woken", "s": s}
    return None


def transcript(events: Iterable[Event]) -> dict[str, list[Entry]]:
    """Per agent, its entries in step order: observations, LLM calls, actions, results.

    Each entry is ``{"k": kind, "s": step, ...}`` with kind ``obs``, ``llm`` (``p`` the
    prompt difference, ``o`` output, ``th`` thought, ``pt``/``ct`` tokens, ``lat``
    seconds), ``act``, ``end``, ``msg``, ``recv``, ``done`` or ``woken``.
    """
    out: dict[str, list[Entry]] = {a: [] for a in AGENTS}
    last_prompt: dict[str, str] = {}
    for ev in events:
        found: tuple[str, Entry] | None
        if isinstance(ev, LLMCall):
            text = _prompt_text(ev.prompt)
            keep = _common_prefix(last_prompt.get(ev.agent, ""), text)
            last_prompt[ev.agent] = text
            found = ev.agent, {
                "k": "llm", "s": ev.step, "p": [keep, text[keep:]], "o": ev.output,
                "th": parse_react(ev.output).thought, "pt": ev.prompt_tokens,
                "ct": ev.completion_tokens, "lat": round(ev.latency_s, 3),
            }  # fmt: skip
        else:
            found = _entry(ev)
        if found is not None and found[0] in out:
            out[found[0]].append(found[1])
    return out


def messages(events: Sequence[Event]) -> list[Entry]:
    """Every SendMessageTool call: step, sender, text, feedback, reason, recipients' fates.

    ``to`` maps each recipient to ``[delivered, step, reason]``: the delivery step for a
    delivered message (later than the send with a latency), the send step for a lost one.
    """
    out: list[Entry] = []
    lost: dict[tuple[int, str], dict[str, str]] = {}
    for ev in events:
        if isinstance(ev, MessageLost):
            lost.setdefault((ev.step, ev.sender), {})[ev.recipient] = ev.reason
    waiting: dict[tuple[str, str], list[Fate]] = {}
    for ev in events:
        if not isinstance(ev, MessageSent):
            continue
        to: dict[str, Fate] = {}
        for recipient in ev.delivered_to:
            to[recipient] = [1, ev.step, "delivered"]
            waiting.setdefault((ev.sender, recipient), []).append(to[recipient])
        for recipient, reason in lost.get((ev.step, ev.sender), {}).items():
            to[recipient] = [0, ev.step, reason]
        out.append(
            {
                "s": ev.step, "from": ev.sender, "t": ev.text, "f": ev.feedback,
                "why": ev.reason, "ok": 1 if ev.delivered_to else 0, "to": to,
            }
        )  # fmt: skip
    # The k-th delivery from a sender to a recipient is its k-th delivered message.
    for ev in events:
        if isinstance(ev, MessageDelivered):
            queue = waiting.get((ev.sender, ev.recipient))
            if queue:
                queue.pop(0)[1] = ev.step
    return out


def propositions(events: Iterable[Event]) -> list[tuple[int, int, str | None]]:
    """``[step, index, actor]`` for each proposition the first time it held."""
    return [(ev.step, ev.index, ev.actor) for ev in events if isinstance(ev, PropositionSatisfied)]


def condition_data(episode: Episode, events: Sequence[Event], condition: str) -> Entry:
    """The view of one episode under one condition (``motion`` 0: a log without motion events)."""
    moves = replay(episode, events)
    ended = [ev for ev in events if isinstance(ev, EpisodeEnded)]
    outcome = ended[-1] if ended else None
    end = max([ev.step for ev in events] + [outcome.sim_steps if outcome else 0] + [1])
    keys = ("success", "percent_complete", "sim_steps", "truncated")
    return {
        "condition": condition,
        "end": end,
        "outcome": {k: getattr(outcome, k) if outcome else None for k in keys},
        "traj": {
            a: [[_r(t), _r(x), _r(y)] for t, x, y in moves.trajectory(a)] for a in moves.bodies
        },
        "objects": {o: [[_r(t), w] for t, w in ch] for o, ch in moves.objects.items()},
        "held": [[a, o, _r(t0), None if t1 is None else _r(t1)] for a, o, t0, t1 in moves.holding],
        "motion": 1 if moves.logged else 0,
        "messages": messages(events),
        "props": propositions(events),
        "transcript": transcript(events),
    }


def _range(config: Mapping[str, object]) -> tuple[float | None, str]:
    sim = config.get("sim")
    if not isinstance(sim, dict):
        sim = {}
    value = sim.get("range", 7.0)
    metric = str(sim.get("range_metric", "euclidean"))
    if value in ("inf", None) or (isinstance(value, float) and math.isinf(value)):
        return None, metric
    return float(value), metric


def episode_data(source: RunSource, episode_id: str, conditions: Sequence[str]) -> Entry:
    """Everything the page of one episode shows, for the given conditions (in that order)."""
    episode = source.episode(episode_id)
    scene = source.scene(episode.scene_id)
    results = {r.condition: r for r in source.results if r.episode_id == episode_id}
    oracle = results.get("oracle")
    radius, metric = _range(source.config)
    per_condition = []
    for condition in conditions:
        events = source.events(condition, episode_id)
        data = condition_data(episode, events, condition)
        rec = results.get(condition)
        data["agents"] = rec.agents if rec is not None else ""
        per_condition.append(data)
    return {
        "run": str(source.meta.get("run_id", source.root.name)),
        "episode": {
            "id": episode.episode_id,
            "scene": episode.scene_id,
            "instruction": episode.instruction,
            "categories": list(episode.categories),
            "oracle_steps": None if oracle is None else oracle.sim_steps,
        },
        "scene": scene_data(scene),
        "types": {o.id: o.type for o in episode.objects},
        "propositions": [describe_proposition(p) for p in episode.evaluation.propositions],
        "range": radius,
        "metric": metric,
        "names": AGENT_NAMES,
        "conditions": per_condition,
    }
