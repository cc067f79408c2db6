"""The laws every sensible channel model and feedback mode keeps, as checks users run.

:func:`check_channel` and :func:`check_feedback` run each law as a Hypothesis property
(strategies from :mod:`cpartnr.testing.strategies`) and return one :class:`LawResult` per
law: ``passed``, ``failed`` with the minimal counter-example Hypothesis shrank to, or
``waived`` because the model names the law in its ``waives`` mapping (with its reason). A
law is never skipped silently. In your own pytest, :func:`channel_law_cases` gives one
case per law to parametrize over::

    import pytest
    from cpartnr.testing.channel_laws import channel_law_cases
    from mypkg.channel import MyChannel

    @pytest.mark.parametrize("law", channel_law_cases(MyChannel()), ids=str)
    def test_channel_law(law):
        law.run()   # fails with the counter-example; a waived law is skipped with its reason

docs/channels.md lists the laws and what each means.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from typing import Generic, Literal, TypeVar

from hypothesis import HealthCheck, Verbosity, given, settings
from hypothesis import strategies as st

from cpartnr.protocol.channel import (
    CHANNEL_LAWS,
    FEEDBACK_LAWS,
    REASONS,
    ChannelModel,
    Delivery,
    FeedbackModel,
    Send,
)
from cpartnr.protocol.tools import MessageFeedback
from cpartnr.testing import strategies as cst

Verdict = Literal["passed", "failed", "waived"]
M = TypeVar("M", bound=ChannelModel | FeedbackModel)
C = TypeVar("C")


class LawBroken(AssertionError):
    """A law does not hold; the message is the counter-example."""


@dataclass(frozen=True)
class LawResult:
    """One law's verdict on one model.

    Attributes:
        law: the law's name.
        meaning: what the law says, in one sentence.
        verdict: ``passed``, ``failed`` or ``waived``.
        detail: the counter-example (failed) or the model's reason (waived).
    """

    law: str
    meaning: str
    verdict: Verdict
    detail: str = ""


def describe(send: Send) -> str:
    """A send as a counter-example shows it (the house by its rooms' count)."""
    s, r = send.sender, send.recipient
    house = f"{send.geometry.scene.scene_id}" if send.geometry is not None else "no house"
    return (
        f"{s.agent_id} in {s.room} at {s.position} -> {r.agent_id} in {r.room} at "
        f"{r.position} (done={r.done}), text={send.text!r}, distance={send.distance}, "
        f"step={send.step}, {send.settings}, {house}"
    )


def _fresh(send: Send, state: tuple[object, ...]) -> Send:
    rng = random.Random()
    rng.setstate(state)
    return replace(send, rng=rng)


# --- the channel laws --------------------------------------------------------------------


def _well_formed(model: ChannelModel, send: Send) -> None:
    d = model.deliver(send)
    problems = []
    if d.reason not in REASONS:
        problems.append(f"reason {d.reason!r} is not one of {', '.join(REASONS)}")
    if d.delivered != (d.reason == "delivered"):
        problems.append(f"delivered={d.delivered} with reason {d.reason!r}")
    if d.recipient != send.recipient.agent_id:
        problems.append(f"recipient {d.recipient!r}")
    if not isinstance(d.delay, int) or d.delay < 0:
        problems.append(f"delay {d.delay!r} is not a whole number >= 0")
    if d.woken and not (d.delivered and send.recipient.done):
        problems.append("woken, but not a delivery to a Done partner")
    if problems:
        raise LawBroken(f"{'; '.join(problems)} for {describe(send)}")


def _empty(model: ChannelModel, send: Send) -> None:
    d = model.deliver(send)
    if d.delivered or d.reason != "empty":
        raise LawBroken(f"{d.reason} (not empty) for {describe(send)}")


def _range_monotone(model: ChannelModel, pair: tuple[Send, float]) -> None:
    send, more = pair
    state = send.rng.getstate()
    near = model.deliver(send)
    wider = replace(send.settings, range=send.settings.range + more)
    far = model.deliver(replace(_fresh(send, state), settings=wider))
    if near.delivered and not far.delivered:
        raise LawBroken(
            f"delivered at range {send.settings.range} but {far.reason} at range "
            f"{wider.range} for {describe(send)}"
        )


def _same_room(model: ChannelModel, send: Send) -> None:
    d = model.deliver(send)
    if not d.delivered:
        raise LawBroken(f"{d.reason} although in the same room: {describe(send)}")


def _deterministic(model: ChannelModel, send: Send) -> None:
    state = send.rng.getstate()
    first = model.deliver(send)
    after = send.rng.getstate()
    again_send = _fresh(send, state)
    again = model.deliver(again_send)
    if first != again or after != again_send.rng.getstate():
        raise LawBroken(f"{first} then {again} for {describe(send)}")


def _done_partner(model: ChannelModel, send: Send) -> None:
    d = model.deliver(send)
    if d.delivered and send.recipient.done and not (send.settings.wake_up and d.woken):
        why = "wake_up is off" if not send.settings.wake_up else "woken is False"
        raise LawBroken(f"a Done partner reached but {why}: {describe(send)}")
    if d.woken and not send.recipient.done:
        raise LawBroken(f"woken is True for an awake partner: {describe(send)}")


def _fifo(model: ChannelModel, pair: tuple[Send, Send]) -> None:
    first, second = pair
    a, b = model.deliver(first), model.deliver(second)
    if a.delivered and b.delivered and first.step + a.delay > second.step + b.delay:
        raise LawBroken(
            f"sent at {first.step} and {second.step}, arriving at {first.step + a.delay} and "
            f"{second.step + b.delay}: {describe(first)}; then {describe(second)}"
        )


def _max_chars(model: ChannelModel, send: Send) -> None:
    d = model.deliver(send)
    limit = send.settings.max_chars
    if d.delivered and limit is not None and len(d.text) > limit:
        raise LawBroken(f"delivered {d.text!r}, longer than {limit}: {describe(send)}")


@st.composite
def _range_pairs(draw: st.DrawFn) -> tuple[Send, float]:
    finite = st.sampled_from([1.0, 3.0, 5.0, 7.0, 10.0]) | st.floats(0.5, 20.0).map(
        lambda r: round(r, 2)
    )
    chosen = draw(cst.channel_settings(range=draw(finite)))
    send = draw(cst.sends(settings=st.just(chosen), apart=draw(st.booleans())))
    return send, draw(st.sampled_from([0.5, 2.0, 5.0, 10.0, float("inf")]))


@st.composite
def _fifo_pairs(draw: st.DrawFn) -> tuple[Send, Send]:
    latency = draw(st.integers(1, 5))
    first = draw(cst.sends(settings=cst.channel_settings(latency=latency)))
    gap = draw(st.integers(0, 5))
    rng = first.rng  # the episode's one RNG serves both sends
    second = replace(first, text=draw(cst.TEXTS), step=first.step + gap, rng=rng)
    return first, second


@dataclass(frozen=True)
class _Law(Generic[M]):
    """A law: what it says, and its test of a model.

    ``test(model, max_examples)`` is '' when the law holds, else the counter-example; the
    type of the law's cases stays inside it (:func:`_law`).
    """

    meaning: str
    test: Callable[[M, int], str]


def _law(
    meaning: str, strategy: Callable[[], st.SearchStrategy[C]], check: Callable[[M, C], None]
) -> _Law[M]:
    def test(model: M, examples: int) -> str:
        return _run(lambda case: check(model, case), strategy(), examples)

    return _Law(meaning, test)


_CHANNEL: dict[str, _Law[ChannelModel]] = {
    "well_formed": _law(
        "a verdict's reason is a known one, delivered exactly when the reason says so, to "
        "the recipient, with a whole delay >= 0, woken only for a Done partner reached",
        lambda: cst.sends(),
        _well_formed,
    ),
    "empty_never_delivered": _law(
        "an empty or blank text is never delivered, with the reason empty",
        lambda: cst.sends(text=st.sampled_from(["", " ", "\t", "  \n "])),
        _empty,
    ),
    "range_monotone": _law(
        "under the same RNG state, a larger range never delivers to fewer",
        _range_pairs,
        _range_monotone,
    ),
    "same_room_in_range": _law(
        "a non-empty message between agents the channel sees in the same room is delivered "
        "(no loss, partner awake)",
        lambda: cst.sends(
            text=cst.TEXTS.filter(str.strip),
            settings=cst.channel_settings(loss_probability=0.0),
            same_room=True,
            recipient_done=False,
        ),
        _same_room,
    ),
    "deterministic": _law(
        "the same send with the same RNG state gives the same verdict and draws the same numbers",
        lambda: cst.sends(),
        _deterministic,
    ),
    "done_partner_woken": _law(
        "a Done partner is reached only if wake_up is on, and then the verdict says woken",
        lambda: cst.sends(),
        _done_partner,
    ),
    "fifo_per_pair": _law(
        "with latency on, two messages between the same pair that both arrive, arrive in "
        "the order they were sent",
        _fifo_pairs,
        _fifo,
    ),
    "max_chars": _law(
        "a delivered text is never longer than max_chars",
        lambda: cst.sends(),
        _max_chars,
    ),
}
assert tuple(_CHANNEL) == CHANNEL_LAWS


# --- the feedback laws -------------------------------------------------------------------

RANGES = (3.0, 7.0, float("inf"))


def _observe(mode: FeedbackModel, d: Delivery, range_m: float) -> tuple[str, MessageFeedback]:
    out = mode.observe(d, range_m=range_m)
    if not (isinstance(out, tuple) and len(out) == 2):
        raise LawBroken(f"observe returned {out!r}, not (text, MessageFeedback), for {d}")
    text, kind = out
    if not isinstance(text, str) or not isinstance(kind, MessageFeedback):
        raise LawBroken(f"observe returned {out!r}, not (text, MessageFeedback), for {d}")
    return text, kind


def _fb_well_formed(mode: FeedbackModel, case: tuple[Delivery, float]) -> None:
    _observe(mode, *case)


def _fb_deterministic(mode: FeedbackModel, case: tuple[Delivery, float]) -> None:
    first, again = _observe(mode, *case), _observe(mode, *case)
    if first != again:
        raise LawBroken(f"{first} then {again} for {case[0]}")


def _refined(mode: FeedbackModel) -> FeedbackModel | None:
    if mode.refines is None:
        return None
    from cpartnr.sim.plugins import make_feedback

    return make_feedback(mode.refines, str(getattr(mode, "preset", "original")))


def _information_order(mode: FeedbackModel, case: tuple[Delivery, Delivery, float]) -> None:
    first, second, range_m = case
    coarser = _refined(mode)
    if coarser is None or _observe(mode, first, range_m)[0] != _observe(mode, second, range_m)[0]:
        return
    a, b = _observe(coarser, first, range_m)[0], _observe(coarser, second, range_m)[0]
    if a != b:
        raise LawBroken(
            f"{mode.name} tells {first} and {second} alike, but {coarser.name} tells them "
            f"apart ({a!r} and {b!r})"
        )


def _kind_within_text(mode: FeedbackModel, case: tuple[Delivery, Delivery, float]) -> None:
    first, second, range_m = case
    (ta, ka), (tb, kb) = _observe(mode, first, range_m), _observe(mode, second, range_m)
    if ta == tb and ka != kb:
        raise LawBroken(f"the same text {ta!r} with the kinds {ka} and {kb}: {first}, {second}")


def _one() -> st.SearchStrategy[tuple[Delivery, float]]:
    return st.tuples(cst.deliveries(), st.sampled_from(RANGES))


def _two() -> st.SearchStrategy[tuple[Delivery, Delivery, float]]:
    return st.tuples(cst.delivery_pairs(), st.sampled_from(RANGES)).map(
        lambda c: (c[0][0], c[0][1], c[1])
    )


_FEEDBACK: dict[str, _Law[FeedbackModel]] = {
    "well_formed": _law("observe returns a text and a MessageFeedback", _one, _fb_well_formed),
    "deterministic": _law("the same verdict gives the same observation", _one, _fb_deterministic),
    "information_order": _law(
        "a mode tells at least as much as the built-in mode it refines: two verdicts it "
        "tells alike, the refined mode tells alike (opaque <= binary <= causal <= traceable)",
        _two,
        _information_order,
    ),
    "kind_within_text": _law(
        "the feedback kind reveals no more than the text: the same text, the same kind",
        _two,
        _kind_within_text,
    ),
}
assert tuple(_FEEDBACK) == FEEDBACK_LAWS


# --- running them ------------------------------------------------------------------------


def _run(check: Callable[[C], None], strategy: st.SearchStrategy[C], examples: int) -> str:
    """'' if the property holds, else the shrunk counter-example (or the error raised)."""

    @settings(
        max_examples=examples,
        database=None,
        deadline=None,
        derandomize=True,
        verbosity=Verbosity.quiet,
        suppress_health_check=list(HealthCheck),
    )
    @given(strategy)
    def prop(case: C) -> None:
        check(case)

    try:
        prop()
    except LawBroken as exc:
        return str(exc)
    except Exception as exc:  # a model that raises breaks the law too
        return f"{type(exc).__name__}: {exc}"
    return ""


@dataclass(frozen=True)
class LawCase:
    """One law on one model, to run in a test (:func:`channel_law_cases`)."""

    law: str
    meaning: str
    model: ChannelModel | FeedbackModel
    waived: str | None
    _check: Callable[[], LawResult]

    def __str__(self) -> str:
        return self.law

    def result(self) -> LawResult:
        """The law's verdict."""
        return self._check()

    def run(self) -> None:
        """Pass, fail with the counter-example, or skip with the model's reason (pytest)."""
        found = self._check()
        if found.verdict == "waived":
            import pytest

            pytest.skip(f"waived by {self.model.name}: {found.detail}")
        if found.verdict == "failed":
            raise LawBroken(f"{self.law}: {found.detail}")


def _cases(model: M, laws: dict[str, _Law[M]], max_examples: int) -> Iterator[LawCase]:
    waives = dict(model.waives)
    for law, rule in laws.items():
        reason = waives.get(law)
        meaning = rule.meaning

        def result(
            law: str = law, meaning: str = meaning, rule: _Law[M] = rule,
            reason: str | None = reason,
        ) -> LawResult:  # fmt: skip
            if reason is not None:
                return LawResult(law, meaning, "waived", reason)
            if law == "information_order" and getattr(model, "refines", None) is None:
                return LawResult(law, meaning, "waived", "refines no built-in mode (refines=None)")
            found = rule.test(model, max_examples)
            return LawResult(law, meaning, "failed" if found else "passed", found)

        yield LawCase(law, meaning, model, reason, result)


def channel_law_cases(model: ChannelModel, max_examples: int = 60) -> list[LawCase]:
    """One case per channel law for ``model`` (parametrize a test over them)."""
    return list(_cases(model, _CHANNEL, max_examples))


def feedback_law_cases(mode: FeedbackModel, max_examples: int = 60) -> list[LawCase]:
    """One case per feedback law for ``mode``."""
    return list(_cases(mode, _FEEDBACK, max_examples))


def check_channel(model: ChannelModel, max_examples: int = 60) -> list[LawResult]:
    """Every channel law's verdict on ``model``, in the order of :data:`CHANNEL_LAWS`."""
    return [case.result() for case in channel_law_cases(model, max_examples)]


def check_feedback(mode: FeedbackModel, max_examples: int = 60) -> list[LawResult]:
    """Every feedback law's verdict on ``mode``, in the order of :data:`FEEDBACK_LAWS`."""
    return [case.result() for case in feedback_law_cases(mode, max_examples)]


def channel_law_meanings() -> dict[str, str]:
    """Law name -> meaning, channel laws then feedback laws (``feedback.`` prefixed)."""
    out = {law: rule.meaning for law, rule in _CHANNEL.items()}
    out.update({f"feedback.{law}": rule.meaning for law, rule in _FEEDBACK.items()})
    return out


def load_model(
    target: str, options: Mapping[str, object] | None = None
) -> ChannelModel | FeedbackModel:
    """A channel model or a feedback mode by name or ``module:attr``, made to be checked.

    A registered channel name is made with ``options``; a registered feedback mode in the
    ``original`` preset; a ``module:attr`` factory is called with ``options`` and must make
    either.

    Raises:
        CpartnrError: unknown, not loadable, or neither a ChannelModel nor a FeedbackModel.
    """
    from cpartnr.errors import CpartnrError
    from cpartnr.sim.plugins import CHANNELS, FEEDBACK, make_channel, make_feedback

    given = dict(options or {})
    if target in CHANNELS.names():
        return make_channel(target, given)
    if target in FEEDBACK.names():
        if given:
            raise CpartnrError(f"feedback mode {target!r} takes no options")
        return make_feedback(target, "original")
    if ":" not in target:
        raise CpartnrError(
            f"unknown channel model or feedback mode {target!r}; use one of "
            f"{', '.join((*CHANNELS.names(), *FEEDBACK.names()))} or module:attr"
        )
    factory = CHANNELS.factory(target)
    try:
        made = factory(**given)
    except (TypeError, ValueError) as exc:
        raise CpartnrError(f"{target}: {exc}") from None
    if isinstance(made, FeedbackModel):
        return made
    if isinstance(made, ChannelModel):
        return make_channel(target, given)  # checks its waivers too
    raise CpartnrError(
        f"{target} made {type(made).__name__}, neither a channel model (name, waives, "
        "deliver) nor a feedback mode (name, refines, waives, observe)"
    )


def check(model: ChannelModel | FeedbackModel, max_examples: int = 60) -> list[LawResult]:
    """The channel laws' verdicts on a channel model, the feedback laws' on a feedback mode."""
    if isinstance(model, FeedbackModel):
        return check_feedback(model, max_examples)
    return check_channel(model, max_examples)
