"""What an environment shows an agent: the LLM agent's text, and a structured ``info``.

The text is the user turn an LLM agent reads (:class:`~cpartnr.agents.llm.prompt.PromptSet`):
at the first decision the system text (with the agent's role) and the task text
(instruction, world, tools, output format) with the first observation, after that the
result, the objects as they are now and the messages. ``info`` holds the same in
structured form, plus the calls that are well-formed now
(:func:`~cpartnr.agents.llm.constrained.action_choices`), for masking.
"""

from __future__ import annotations

import copy
import dataclasses

from cpartnr.agents.llm.constrained import action_choices
from cpartnr.agents.llm.prompt import PromptSet
from cpartnr.protocol.agent import EpisodeView, Observation

MESSAGE_CHOICE = "SendMessageTool[<message>]"
"""How ``valid_actions`` lists SendMessageTool: any message text goes between the brackets."""
VALID_ACTIONS_LIMIT = 10_000
"""Enough for every call well-formed now in the houses of the dataset."""


def snapshot(observation: Observation) -> Observation:
    """The observation with a copy of its world graph (the engine's own keeps changing)."""
    return dataclasses.replace(observation, world=copy.deepcopy(observation.world))


def observation_text(
    prompts: PromptSet, view: EpisodeView, observation: Observation, first: bool, list_states: bool
) -> str:
    """The user turn an LLM agent would read for this observation."""
    world = observation.world.to_text(list_states)
    if first:
        opening = prompts.opening(view, "react", world, observation.text)
        return f"{opening.system}\n\n{opening.task}"
    return prompts.observation(prompts.turn("", observation, list_states))


Info = dict[str, object]
"""An agent's ``info``: the structured view, ``valid_actions``, ``action_mask`` (docs/env.md)."""


def observation_info(view: EpisodeView, observation: Observation, percent_complete: float) -> Info:
    """The structured view of one decision (a new dict, sharing nothing with earlier ones).

    Keys: ``observation`` (the :class:`~cpartnr.protocol.agent.Observation`, with its own
    copy of the world graph), ``world`` (that graph), ``result``, ``messages``,
    ``step``, ``room``, ``last_action``, ``last_success``, ``woken``, ``failure`` (why the
    last action failed, a :data:`~cpartnr.protocol.tools.FailureKind`, else None),
    ``feedback`` (what a send's feedback revealed, else None), ``valid_actions`` and
    ``percent_complete``.
    """
    obs = snapshot(observation)
    last = obs.last_action
    valid = action_choices(
        view,
        obs.world,
        room=obs.position_room,
        message_choice=MESSAGE_CHOICE,
        limit=VALID_ACTIONS_LIMIT,
    )
    return {
        "observation": obs,
        "world": obs.world,
        "result": obs.result,
        "messages": list(obs.messages),
        "step": obs.step,
        "room": obs.position_room,
        "last_action": None if last is None else last.text,
        "last_success": obs.last_success,
        "woken": obs.woken,
        "failure": obs.last_failure,
        "feedback": obs.feedback,
        "valid_actions": valid,
        "action_mask": tuple(valid),
        "percent_complete": percent_complete,
    }
