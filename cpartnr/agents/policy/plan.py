"""Making a short plan from beliefs: fetch and place, use a skill, search, wait or stop.

A plan is a handful of actions for one subgoal (``Rearrange``, or Navigate / Open / Pick /
Place when a container is in the way). Subgoals are tried in the order of
:mod:`~cpartnr.agents.policy.goals`; one is ready when every subgoal before it in the
temporal order has held once. When nothing is ready the agent searches (the nearest
unexplored room, then closed containers), waits for its partner, or stops.
"""

from __future__ import annotations

from cpartnr.agents.policy.comm import FINISHED_TEXT, claim_text, missing_text
from cpartnr.agents.policy.core import DONE, WAIT, Core, call
from cpartnr.agents.policy.goals import Subgoal
from cpartnr.protocol.actions import Action

Target = tuple[str, str, str | None]
"""(relation, furniture, next-to reference or None)."""


class Planner(Core):
    """The planning half of a scripted agent; the roles add their hooks."""

    # --- role hooks with defaults -------------------------------------------------------

    def _role_messages(self) -> None:
        """Queue messages the role sends before planning (the robot's requests)."""

    def _searches_for(self, goal: Subgoal) -> bool:
        """Whether the agent explores to find this subgoal's objects."""
        return self.can_do(goal)

    def _watch_target(self, pending: list[Subgoal]) -> str | None:
        """Where to stand while waiting for the partner (None: wait where it is)."""
        return None

    # --- choosing subgoals --------------------------------------------------------------

    def open_goals(self) -> list[Subgoal]:
        """Subgoals this agent still works on, in order (believed not holding, not given up)."""
        mem = self.mem
        out = []
        for goal in self.goalset.ordered():
            i = goal.index
            if i in mem.blocked or i in mem.left or i in mem.trusted or not self.can_do(goal):
                continue
            if i in mem.ever and not goal.terminal:
                continue
            if not self.goal_holds(goal):
                out.append(goal)
        return out

    def ready(self, goal: Subgoal) -> bool:
        """Whether every prerequisite has held once (a given-up prerequisite blocks it)."""
        if any(a in self.mem.blocked for a in goal.after):
            self.mem.blocked.add(goal.index)
            return False
        return all(a in self.mem.ever for a in goal.after)

    def _plan(self, again: bool = True) -> list[Action]:
        held = self._held()
        if held is not None:
            return self._plan_held(held)
        self._role_messages()
        for goal in self.open_goals():
            if not self.ready(goal):
                continue
            actions = self._plan_place(goal) if goal.kind != "state" else self._plan_state(goal)
            if actions:
                self.current = goal.index
                self.mem.idle_waits = 0
                return actions
        return self._idle(again)

    def _held(self) -> str | None:
        for obj, belief in self.world.objects.items():
            if belief.held_by == self.view.agent_id:
                return obj
        return None

    # --- placements ---------------------------------------------------------------------

    def _counts(self, goal: Subgoal, obj: str) -> bool:
        if goal.satisfies(obj, self.belief(obj), self.scene) is None:
            return False
        refs = () if (goal.index, obj) in self.mem.no_refs else goal.refs_of(obj)
        return not refs or any(self.next_to(obj, r) for r in refs)

    def _fetchable(self, goal: Subgoal) -> list[str]:
        """Objects of a subgoal this agent may fetch: located, free, not counting yet."""
        mem, out = self.mem, []
        for obj in goal.objects:
            belief = self.belief(obj)
            if belief is None or belief.furniture is None or obj in mem.partner_claims:
                continue
            if not self._counts(goal, obj):
                out.append(obj)
        return out

    def _plan_place(self, goal: Subgoal) -> list[Action]:
        for obj in self._by_distance(self._fetchable(goal)):
            target = self.target(goal, obj)
            if target is None:
                continue
            if self.comm.claim_objects and obj not in self.mem.my_claims:
                self.mem.my_claims.add(obj)
                self.say(claim_text(obj))
            return self._fetch(obj, target)
        return []

    def target(self, goal: Subgoal, obj: str) -> Target | None:
        """Where ``obj`` goes for this subgoal (None: not yet known, or not yet possible).

        With a next-to reference: the reference's furniture, once the reference stands
        where the subgoal wants it; None while a reference is unfound or still to be moved.
        """
        refs = () if (goal.index, obj) in self.mem.no_refs else goal.refs_of(obj)
        unlocated = False
        for ref in refs:
            belief = self.belief(ref)
            if belief is None or belief.furniture is None:
                unlocated = True
                continue
            if goal.kind == "next_to":
                return (belief.relation or "on", belief.furniture, ref)
            if goal.satisfies(ref, belief, self.scene) is not None:
                return (goal.relation, belief.furniture, ref)
        if refs and (unlocated or goal.kind == "next_to" or self._someone_moves(refs)):
            return None
        if refs:
            # No reference can be where this placement goes: place it without next-to.
            self.mem.no_refs.add((goal.index, obj))
        if not goal.targets:
            return None
        start = self.belief(obj)
        origin = start.furniture if start is not None and start.furniture else None
        best = self.explorer.nearest_from(origin, list(goal.targets), self.world)
        return None if best is None else (goal.relation, best, None)

    def _someone_moves(self, refs: tuple[str, ...]) -> bool:
        return any(g.kind == "place" and set(g.objects) & set(refs) for g in self.goalset.goals)

    def _fetch(self, obj: str, target: Target) -> list[Action]:
        """Go to the object (if in another room, look first), pick it, carry it, place it."""
        relation, furniture, ref = target
        belief = self.belief(obj)
        assert belief is not None and belief.furniture is not None
        source = belief.furniture
        if obj not in self.world.objects:
            return [call("Navigate", source)]  # a partner told us: go and see it
        if self.look_first and self.scene.furniture_by_id[source].room != self.explorer.here_room:
            return [call("Navigate", obj)]  # the belief may be stale: see it before carrying
        self.mem.origin[obj] = (source, belief.relation or "on")
        args = (obj, relation, furniture, "next_to" if ref else "None", ref or "None")
        open_source = source in self.mem.closed_known
        open_target = relation == "within" and self._maybe_closed(furniture)
        if self.use_rearrange and not open_source and not open_target:
            return [call("Rearrange", *args)]
        actions = [call("Navigate", source), call("Open", source)] if open_source else []
        actions += [call("Navigate", obj), call("Pick", obj), call("Navigate", furniture)]
        if open_target:
            actions.append(call("Open", furniture))
        return [*actions, call("Place", *args)]

    def _maybe_closed(self, furniture: str) -> bool:
        spec = self.scene.furniture_by_id[furniture]
        if not spec.articulated or furniture in self.mem.open_known:
            return False
        inside = any(
            b.furniture == furniture and b.relation == "within" for b in self.world.objects.values()
        )
        return furniture in self.mem.closed_known or not inside

    def _by_distance(self, names: list[str]) -> list[str]:
        dist = {n: self.explorer.distance_to(n, self.world) for n in names}
        return sorted(names, key=lambda n: (dist[n], names.index(n)))

    # --- state skills (the human's) -----------------------------------------------------

    def _plan_state(self, goal: Subgoal) -> list[Action]:
        skill = goal.skill
        if skill is None or skill not in self.tools:
            self.mem.blocked.add(goal.index)
            return []
        for obj in self._by_distance(self._state_candidates(goal)):
            belief = self.belief(obj)
            assert belief is not None and belief.furniture is not None
            if obj not in self.world.objects:
                return [call("Navigate", belief.furniture)]
            if (
                self._needs_faucet(skill, belief.type)
                and belief.furniture not in self.world.faucets
            ):
                faucet = self.explorer.nearest_from(
                    belief.furniture, list(self.world.faucets), self.world
                )
                if faucet is None:
                    self.mem.blocked.add(goal.index)
                    return []
                self.mem.origin[obj] = (belief.furniture, belief.relation or "on")
                return [
                    call("Navigate", obj),
                    call("Pick", obj),
                    call("Navigate", faucet),
                    call(skill, obj),
                ]
            return [call("Navigate", obj), call(skill, obj)]
        return []

    def _state_candidates(self, goal: Subgoal) -> list[str]:
        out = []
        for obj in goal.objects:
            belief = self.belief(obj)
            if belief is None or belief.furniture is None or obj in self.mem.partner_claims:
                continue
            if belief.states.get(goal.state) != goal.value:
                out.append(obj)
        return out

    def _needs_faucet(self, skill: str, otype: str) -> bool:
        return skill == "Fill" or (skill == "Clean" and otype in self.mem.faucet_types)

    # --- holding something --------------------------------------------------------------

    def _plan_held(self, obj: str) -> list[Action]:
        """Place the held object for a ready subgoal, use a skill on it, or put it back."""
        for goal in self.open_goals():
            if obj not in goal.objects or not self.ready(goal):
                continue
            if goal.kind == "state":
                acts = self._state_on_held(goal, obj)
            else:
                target = self.target(goal, obj)
                acts = self._carry(obj, target) if target is not None else []
            if acts:
                self.current = goal.index
                return acts
        self.current = None
        source, relation = self.mem.origin.get(obj, (f"floor_{self.explorer.here_room}", "on"))
        put_back = call("Place", obj, relation, source, "None", "None")
        if self.mem.failures[put_back.text] >= 2:
            source, relation = f"floor_{self.explorer.here_room}", "on"
        return self._carry(obj, (relation, source, None))

    def _carry(self, obj: str, target: Target) -> list[Action]:
        relation, furniture, ref = target
        actions = [call("Navigate", furniture)]
        if relation == "within" and self._maybe_closed(furniture):
            actions.append(call("Open", furniture))
        args = (obj, relation, furniture, "next_to" if ref else "None", ref or "None")
        return [*actions, call("Place", *args)]

    def _state_on_held(self, goal: Subgoal, obj: str) -> list[Action]:
        skill = goal.skill
        belief = self.belief(obj)
        if skill is None or skill not in self.tools or belief is None:
            return []
        if belief.states.get(goal.state) == goal.value:
            return []
        if self._needs_faucet(skill, belief.type):
            faucet = self.explorer.nearest(list(self.world.faucets), self.world)
            return [] if faucet is None else [call("Navigate", faucet), call(skill, obj)]
        return [call(skill, obj)]

    # --- nothing to do right now --------------------------------------------------------

    def _idle(self, again: bool) -> list[Action]:
        search = self._search()
        if search:
            return search
        pending = self.open_goals()
        if pending:
            return self._wait(pending, again)
        return self._finish()

    def _search(self) -> list[Action]:
        """Explore the nearest unexplored room, then open containers, for unlocated objects."""
        if not any(self._unlocated(g) for g in self.goalset.ordered()):
            return []
        explorer = self.explorer
        budget = self.search_rooms
        if budget is None or len(explorer.explored) < budget:
            # Marked explored / opened when issued (see Core.decide), not here: a detour
            # may drop this plan before it runs.
            room = explorer.next_room(self.world)
            if room is not None:
                return [call("Explore", room)]
            container = explorer.next_container(self.world)
            if container is not None:
                return [call("Navigate", container), call("Open", container)]
        # Nothing left to search (or the budget is spent): the partner may still find them.
        self.mem.left.update(g.index for g in self.goalset.ordered() if self._unlocated(g))
        return []

    def _unlocated(self, goal: Subgoal) -> bool:
        """Whether a subgoal the agent works on is stuck only because objects are unfound."""
        mem = self.mem
        if goal.index in mem.blocked or goal.index in mem.left or goal.index in mem.ever:
            return False
        if not self._searches_for(goal) or any(a in mem.blocked for a in goal.after):
            return False
        names = goal.objects + tuple(r for _, refs in goal.refs for r in refs)
        return any(
            (b := self.belief(o)) is None or (b.furniture is None and b.held_by is None)
            for o in names
            if o not in mem.partner_claims
        )

    def _wait(self, pending: list[Subgoal], again: bool) -> list[Action]:
        """Wait for the partner, a bounded number of times; stale claims expire."""
        mem = self.mem
        mem.idle_waits += 1
        if mem.idle_waits > self.comm.max_idle_waits:
            mem.blocked.update(g.index for g in pending)
            return self._finish()
        if mem.idle_waits > self.comm.announcement_waits and mem.partner_claims:
            # No news of what the partner took: look at the goal objects oneself.
            mem.partner_claims.clear()
            if again:
                return self._plan(again=False)
        watch = self._watch_target(pending)
        if watch is not None and watch != mem.watching:
            mem.watch_target = watch  # watching once the walk there has succeeded
            return [call("Navigate", watch)]
        return [WAIT]

    def _finish(self) -> list[Action]:
        # A partner known to be finished would only be woken up for nothing.
        mem = self.mem
        if not self.comm.announce_finished:
            return [DONE]
        missing = self._missing()
        for obj in missing:
            self.say(missing_text(obj))
        if not missing and not mem.finished_sent and not mem.partner_finished:
            mem.finished_sent = True
            self.say(FINISHED_TEXT)
        return [DONE]

    def _missing(self) -> list[str]:
        """Objects of subgoals left to the partner that this agent never found."""
        out: list[str] = []
        for goal in self.goalset.ordered():
            if goal.index not in self.mem.left or goal.index in self.mem.ever:
                continue
            out += [o for o in goal.objects if self.belief(o) is None and o not in out]
        return out
