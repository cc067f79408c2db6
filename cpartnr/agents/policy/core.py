"""The decision loop both scripted roles share: read the observation, then act.

Each decision first takes in what the observation holds: the result of the last action
(position, failures and what to do about them, the channel's feedback), the partner's
messages, and the updated world graph. Then it sends what it has to say, continues the
current short plan, or makes a new plan (:mod:`cpartnr.agents.policy.plan`). Nothing here
reads the true state of the episode.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque

from cpartnr.agents.policy.comm import (
    CommPolicy,
    Feedback,
    location_text,
    parse_notes,
    placed_text,
    read_feedback,
    split_message_line,
    state_text,
)
from cpartnr.agents.policy.explore import Explorer
from cpartnr.agents.policy.goals import STATE_OF_SKILL, GoalCache, Subgoal, holds
from cpartnr.agents.policy.memory import Hint, Memory
from cpartnr.protocol.actions import MESSAGE_TOOL, Action
from cpartnr.protocol.agent import EpisodeView, Observation
from cpartnr.protocol.tools import FailureKind, MessageFeedback
from cpartnr.scene.worldgraph import ObjectBelief, WorldGraph

DONE = Action.call("Done")
WAIT = Action.call("Wait")
STATE_SKILLS = ("Clean", "Fill", "PowerOn", "PowerOff")


def call(tool: str, *args: str) -> Action:
    """A well-formed tool call (what ``Action.call`` builds, made once)."""
    return Action(tool=tool, args=args, raw=f"{tool}[{', '.join(args)}]")


class Core(ABC):
    """One scripted agent's episode: memory, observation intake, messages, failures.

    Subclasses supply ``_plan`` (what to do when no plan is under way) and the role
    hooks ``can_do`` and ``trusts_finished``.
    """

    def __init__(
        self,
        view: EpisodeView,
        comm: CommPolicy,
        use_rearrange: bool = True,
        search_rooms: int | None = None,
        look_first: bool = False,
        goal_cache: GoalCache | None = None,
    ) -> None:
        self.view = view
        self.scene = view.scene
        self.comm = comm
        self.use_rearrange = use_rearrange
        self.search_rooms = search_rooms
        self.look_first = look_first
        cache = goal_cache or GoalCache(size=1)
        self.goalset = cache.get(view.evaluation, view.scene)
        self.explorer = Explorer(view.scene, view.geometry)
        self.mem = Memory()
        self.tools = frozenset(view.tool_names)
        self.channel = MESSAGE_TOOL in self.tools
        self.queue: deque[Action] = deque()
        self.outbox: list[str] = []
        self.sending: tuple[str, int, bool] | None = None
        self.current: int | None = None
        self.world = WorldGraph(view.agent_id, {}, {}, ())  # the engine's graph replaces it
        self._just_did: tuple[str, tuple[str, ...]] | None = None
        self._goal_objects = {o for g in self.goalset.goals for o in g.objects}
        self._central: str | None = None
        self._holds: dict[int, bool] = {}
        """Subgoal status memo for one decision (beliefs do not change within one)."""

    # --- hooks --------------------------------------------------------------------------

    @abstractmethod
    def can_do(self, goal: Subgoal) -> bool:
        """Whether this role works on the subgoal itself."""

    @abstractmethod
    def trusts_finished(self, goal: Subgoal) -> bool:
        """Whether the partner's "I am finished" makes this agent believe the subgoal done."""

    @abstractmethod
    def _plan(self) -> list[Action]:
        """The role's next actions for the current beliefs."""

    # --- the decision -------------------------------------------------------------------

    def decide(self, obs: Observation) -> Action:
        """The next action for an observation (one planning cycle)."""
        self.world = obs.world
        self._holds.clear()
        self._absorb(obs)
        if not self.queue:
            # Plan first, so that news and the next claim travel in one message.
            self.current = None
            self.queue.extend(self._plan())
        if self.outbox and self.channel:
            return self._send_outbox()
        self.outbox.clear()
        action = self.queue.popleft() if self.queue else DONE
        self._on_issue(action)
        return action

    def _on_issue(self, action: Action) -> None:
        """What issuing an action settles: a room is explored, a container opened, once."""
        if action.tool == "Explore":
            self.explorer.explored.add(action.args[0])
        elif action.tool == "Open":
            self.explorer.opened.add(action.args[0])

    def belief(self, obj: str) -> ObjectBelief | None:
        """This agent's belief about an object (world graph, overlaid by partner messages)."""
        return self.mem.belief(self.world, obj)

    def next_to(self, a: str, b: str) -> bool:
        """Whether this agent believes ``a`` is next to ``b``."""
        return self.mem.next_to(self.world, a, b)

    def goal_holds(self, goal: Subgoal) -> bool:
        """Whether this agent believes the subgoal holds now (memoised per decision)."""
        found = self._holds.get(goal.index)
        if found is None:
            found = holds(goal, self.belief, self.scene, self.next_to)
            self._holds[goal.index] = found
        return found

    def say(self, sentence: str) -> None:
        """Queue a sentence for the next message (each sentence is said once)."""
        if self.channel and sentence not in self.mem.said and sentence not in self.outbox:
            self.outbox.append(sentence)

    # --- taking in an observation -------------------------------------------------------

    def _absorb(self, obs: Observation) -> None:
        last = obs.last_action
        self._just_did = None
        if last is not None and last.error is None and last.tool != "Done":
            if last.tool == MESSAGE_TOOL:
                self._on_feedback(last, obs.feedback)
            elif obs.last_success:
                self._on_success(last)
            else:
                self._on_failure(last, obs.last_failure)
        self.explorer.set_room(obs.position_room)
        for line in obs.messages:
            self._on_message(line)
        self._refresh()

    def _on_success(self, action: Action) -> None:
        tool, args, mem = action.tool, action.args, self.mem
        self._just_did = (tool, args)
        # The same successful action again and again means the plan does not progress.
        mem.repeats = mem.repeats + 1 if action.text == mem.last_success else 0
        mem.last_success = action.text
        if mem.repeats >= 2 and self.current is not None and tool != "Wait":
            mem.blocked.add(self.current)
        if tool in ("Navigate", "Explore"):
            self.explorer.moved_to(args[0], self.world)
            if args[0] == mem.watch_target:
                mem.watching = args[0]
        elif tool in ("Place", "Rearrange"):
            obj, _, furniture, _, ref = args
            self.explorer.moved_to(furniture, self.world)
            mem.moved_by_me.add(obj)
            mem.origin.pop(obj, None)
            if ref.lower() != "none":
                mem.pairs.add(frozenset((obj, ref)))
        elif tool == "Pick":
            mem.moved_by_me.add(args[0])
        elif tool == "Open":
            mem.open_known.add(args[0])
            mem.closed_known.discard(args[0])
        elif tool == "Close":
            mem.open_known.discard(args[0])

    def _on_failure(self, action: Action, kind: FailureKind | None) -> None:
        mem = self.mem
        mem.failures[action.text] += 1
        self.queue.clear()
        if mem.failures[action.text] >= 3 and self.current is not None:
            mem.blocked.add(self.current)
        obj = action.args[0] if action.args else ""
        if kind == "held_by_other":
            mem.partner_claims.add(obj)
        elif kind in ("inside_closed", "closed_furniture"):
            placing = kind == "closed_furniture" and len(action.args) >= 3
            belief = self.belief(obj)
            where = action.args[2] if placing else (belief.furniture if belief else None)
            if where:
                mem.closed_known.add(where)
                mem.open_known.discard(where)
        elif kind == "needs_faucet":
            belief = self.belief(obj)
            if belief is not None:
                mem.faucet_types.add(belief.type)
        elif self.current is not None and kind in (
            "not_afforded",
            "no_placement",
            "tool_not_found",
        ):
            mem.blocked.add(self.current)

    def _on_feedback(self, action: Action, told: MessageFeedback | None) -> None:
        feedback = read_feedback(told)
        if feedback.partner_room:
            self.mem.partner_room = feedback.partner_room
        sent = action.args[0] if action.args else ""
        if self.sending is None or self.sending[0] != sent:
            self.sending = None
            return
        _, tries, retryable = self.sending
        reaction = self.comm.reaction(self.view.condition, feedback, tries) if retryable else "none"
        if reaction == "none":
            self.sending = None
            return
        self.sending = (sent, tries + 1, retryable)
        self.queue.clear()
        self.queue.extend([self._detour(reaction, feedback), call(MESSAGE_TOOL, sent)])

    def _detour(self, reaction: str, feedback: Feedback) -> Action:
        """Wait (binary), or walk to the partner (causal: last heard of; traceable: reported)."""
        if reaction == "wait":
            return WAIT
        room = feedback.partner_room if reaction == "walk_room" else None
        room = room or self.mem.partner_room or self._central_room()
        if room == self.explorer.here_room or room not in self.scene.room_by_id:
            return WAIT
        return call("Navigate", room)

    def _central_room(self) -> str:
        if self._central is None:
            self._central = self.explorer.room_centre_guess()
        return self._central

    def _on_message(self, line: str) -> None:
        parsed = split_message_line(line)
        if parsed is None:
            return
        mem = self.mem
        for note in parse_notes(parsed[1]):
            if note.kind == "location":
                mem.partner_room = note.room
            elif note.kind == "claim" and note.obj in self._goal_objects:
                if not (self.view.is_robot and note.obj in mem.my_claims):
                    mem.partner_claims.add(note.obj)
            elif (
                note.kind in ("placed", "request") and note.furniture in self.scene.furniture_by_id
            ):
                seen = self.world.objects.get(note.obj)
                then = None if seen is None else seen.furniture
                mem.hints[note.obj] = Hint(note.furniture, note.relation or "on", then)
                if note.kind == "placed":
                    mem.partner_claims.discard(note.obj)
                    if note.ref:
                        mem.pairs.add(frozenset((note.obj, note.ref)))
            elif note.kind == "state" and note.skill in STATE_OF_SKILL:
                state, value = STATE_OF_SKILL[note.skill]
                mem.hint_states.setdefault(note.obj, {})[state] = value
            elif note.kind == "finished":
                mem.partner_finished = True
            elif note.kind == "missing":
                mem.partner_missing.add(note.obj)
                mem.asked.difference_update(
                    g.index for g in self.goalset.goals if note.obj in g.objects
                )

    def _refresh(self) -> None:
        """Update first sightings, next-to pairs and which subgoals have held once."""
        mem, world = self.mem, self.world
        for obj, belief in world.objects.items():
            if obj not in mem.first_seen and not belief.unknown:
                mem.first_seen[obj] = belief.furniture
        if mem.pairs:
            mem.pairs = {
                p
                for p in mem.pairs
                if all((b := self.belief(o)) is None or b.held_by is None for o in p)
            }
        for goal in self.goalset.goals:
            if goal.index in mem.left and self._located(goal):
                mem.left.discard(goal.index)  # seen since, or a partner said where
            if goal.index in mem.ever:
                continue
            if (
                mem.partner_finished
                and self.trusts_finished(goal)
                and not (set(goal.objects) & mem.partner_missing)
            ):
                mem.ever.add(goal.index)
                mem.trusted.add(goal.index)
            elif self.goal_holds(goal):
                mem.ever.add(goal.index)
                self._announce(goal)

    def _located(self, goal: Subgoal) -> bool:
        return any(
            (b := self.belief(o)) is not None and b.furniture is not None for o in goal.objects
        )

    def _announce(self, goal: Subgoal) -> None:
        """Say that a subgoal another one waits for is done, if this agent just did it."""
        did = self._just_did
        if not (
            did and self.comm.announce_prerequisites and self.goalset.has_successors(goal.index)
        ):
            return
        tool, args = did
        if not args or args[0] not in goal.objects:
            return
        if tool in ("Place", "Rearrange"):
            ref = None if args[4].lower() == "none" else args[4]
            self.say(placed_text(args[0], args[1], args[2], ref))
        elif tool in STATE_SKILLS:
            self.say(state_text(tool, args[0]))

    # --- sending ------------------------------------------------------------------------

    def _send_outbox(self) -> Action:
        sentences, self.outbox = self.outbox, []
        self.mem.said.update(sentences)
        retryable = self.comm.retry_claims or any(
            not s.startswith("I am taking") for s in sentences
        )
        if self.comm.share_location and self.explorer.here_room:
            sentences = [*sentences, location_text(self.explorer.here_room)]
        text = " ".join(sentences)
        self.sending = (text, 0, retryable)
        return call(MESSAGE_TOOL, text)
