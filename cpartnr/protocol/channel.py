"""The channel's plugin contract: what a channel model sees at a send and what it decides.

A **channel model** decides the fate of one message to one recipient: it gets a
:class:`Send` (both agents as the channel sees them, their distance by the configured
metric, the text, the step, the episode's seeded RNG, the house and the channel's
settings) and returns a :class:`Delivery` (delivered or not, why, the text as delivered,
how many steps later it arrives, whether it wakes a Done partner). A **feedback mode**
turns that Delivery into what the sender is told: a text and a
:class:`~cpartnr.protocol.tools.MessageFeedback` kind.

Both are plain objects with a ``name`` and one method (:class:`ChannelModel`,
:class:`FeedbackModel`); they are made by factories that installed packages register in the
entry-point groups ``cpartnr.channels`` and ``cpartnr.feedback``
(:mod:`cpartnr.sim.plugins`), or that ``--channel module:attr`` names. The laws every
sensible channel keeps (docs/channels.md) are named in :data:`CHANNEL_LAWS` and
:data:`FEEDBACK_LAWS`; a model waives one only by naming it in its ``waives`` mapping,
with the reason (``cpartnr.testing.channel_laws`` checks the others).
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final, Literal, Protocol, get_args, runtime_checkable

from cpartnr.protocol.conditions import FeedbackMode
from cpartnr.protocol.tools import MessageFeedback
from cpartnr.scene.geometry import Point

if TYPE_CHECKING:
    from cpartnr.scene.geometry import Geometry

Reason = Literal["delivered", "out_of_range", "partner_done", "lost", "empty", "dropped"]
"""Why a message was or was not delivered (the feedback texts have one per reason)."""
REASONS: Final[tuple[Reason, ...]] = get_args(Reason)

UNKNOWN_ROOM: Final = "unknown"
"""The room of an agent the robot's world graph cannot place."""

ChannelLaw = Literal[
    "well_formed",
    "empty_never_delivered",
    "range_monotone",
    "same_room_in_range",
    "deterministic",
    "done_partner_woken",
    "fifo_per_pair",
    "max_chars",
]
"""The laws of a channel model (docs/channels.md says what each means)."""
CHANNEL_LAWS: Final[tuple[ChannelLaw, ...]] = get_args(ChannelLaw)

FeedbackLaw = Literal["well_formed", "deterministic", "information_order", "kind_within_text"]
"""The laws of a feedback mode (docs/channels.md)."""
FEEDBACK_LAWS: Final[tuple[FeedbackLaw, ...]] = get_args(FeedbackLaw)


@dataclass(frozen=True, slots=True)
class Endpoint:
    """One agent as the channel sees it at the send instant.

    Attributes:
        agent_id: the agent.
        room: its room as the channel sees it: the robot's world-graph estimate (possibly
            :data:`UNKNOWN_ROOM`), or the true room with ``channel_true_rooms``.
        position: its position in metres.
        done: it is in the Done state.
    """

    agent_id: str
    room: str
    position: Point
    done: bool = False


@dataclass(frozen=True, slots=True)
class ChannelSettings:
    """The channel's options of the episode (SimConfig fields of the same names).

    Attributes:
        range: the delivery range in metres; 0 or ``inf`` for any distance.
        range_metric: ``euclidean`` or ``geodesic`` (how :attr:`Send.distance` was measured).
        wake_up: a message may wake a Done partner.
        loss_probability: the chance a deliverable message is lost.
        latency: steps between a send and its delivery.
        max_chars: the longest text delivered (None: no limit).
        same_room_only: only the same room counts, the range is ignored.
    """

    range: float = 7.0
    range_metric: Literal["euclidean", "geodesic"] = "euclidean"
    wake_up: bool = True
    loss_probability: float = 0.0
    latency: int = 0
    max_chars: int | None = None
    same_room_only: bool = False


@dataclass(frozen=True, slots=True)
class Send:
    """Everything a channel model may look at to decide one message to one recipient.

    Attributes:
        sender: the sender.
        recipient: the recipient.
        text: the bracket content of ``SendMessageTool[...]``, as the agent wrote it.
        distance: their distance in metres by ``settings.range_metric`` (Euclidean: rounded
            to 2 decimals, as the original measures it; geodesic: the walking path).
        step: the send instant (sim steps).
        rng: the episode's seeded RNG; draw from it, never from ``random``, so that a
            seed replays the episode. Draw the same numbers whatever the outcome if you
            want ``range_monotone`` to hold under a seed.
        settings: the channel's options.
        geometry: the house (:class:`~cpartnr.scene.geometry.Geometry`: rooms are
            rectangles, doors points), or None where a test gives no house.
    """

    sender: Endpoint
    recipient: Endpoint
    text: str
    distance: float
    step: int
    rng: random.Random
    settings: ChannelSettings
    geometry: Geometry | None = None


@dataclass(frozen=True)
class Delivery:
    """The fate of one message to one recipient (what a channel model returns).

    Attributes:
        delivered: whether the recipient receives it.
        reason: ``delivered``, or why not: ``out_of_range``, ``partner_done`` (Done and
            ``wake_up`` off), ``lost``, ``empty``, ``dropped`` (no recipient: the
            ``first_message_drop`` quirk).
        recipient: the recipient's agent id.
        partner_room: the recipient's room as the channel saw it (traceable prints it).
        distance: the distance between sender and recipient, rounded to 2 decimals.
        text: the text the recipient receives.
        woken: the recipient was Done at the send and this message wakes it (the courier
            wakes a recipient that is Done when the message arrives, if ``wake_up`` is on).
        delay: steps from the send to the arrival (``settings.latency`` for the built-ins).
    """

    delivered: bool
    reason: Reason
    recipient: str
    partner_room: str
    distance: float
    text: str
    woken: bool = False
    delay: int = 0


@runtime_checkable
class ChannelModel(Protocol):
    """Decides who receives a message. Made by a factory ``factory(**options)``.

    Attributes:
        name: the model's name (run.json and the law report show it).
        waives: the laws of :data:`CHANNEL_LAWS` this model does not keep, each with the
            reason (``{"same_room_in_range": "walls block within a room too"}``); every
            other law is checked.
    """

    name: str
    waives: Mapping[str, str]

    def deliver(self, send: Send) -> Delivery:
        """The fate of ``send``; must not mutate anything but ``send.rng``."""
        ...


@runtime_checkable
class FeedbackModel(Protocol):
    """Tells the sender of a message what became of it. Made by ``factory(preset=...)``.

    Made once per name and wording preset in a process, so ``observe`` must be a pure
    function of its arguments. A mode may carry a ``preset`` attribute: the law
    ``information_order`` compares it with the refined mode in that preset.

    Attributes:
        name: the mode's name.
        refines: the built-in mode this one tells at least as much as (``information_order``:
            two sends it tells alike, the refined mode tells alike too), or None.
        waives: the laws of :data:`FEEDBACK_LAWS` it does not keep, with the reason.
    """

    name: str
    refines: FeedbackMode | None
    waives: Mapping[str, str]

    def observe(self, delivery: Delivery, *, range_m: float) -> tuple[str, MessageFeedback]:
        """The sender's observation text and feedback kind after ``delivery``.

        Args:
            delivery: the channel model's verdict.
            range_m: the range the rule applied (``inf`` for any distance).
        """
        ...
