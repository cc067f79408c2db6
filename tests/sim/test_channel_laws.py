"""The channel's laws on every built-in model and mode; broken examples fail the right law."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import pytest

from cpartnr.protocol.channel import CHANNEL_LAWS, FEEDBACK_LAWS, Delivery, Send
from cpartnr.protocol.conditions import FEEDBACK_MODES, FeedbackMode
from cpartnr.protocol.tools import MessageFeedback
from cpartnr.sim.channel import same_room
from cpartnr.sim.channel_models import PartnrChannel
from cpartnr.sim.plugins import CHANNELS, make_channel, make_feedback
from cpartnr.testing.channel_laws import (
    LawBroken,
    channel_law_cases,
    check_channel,
    check_feedback,
    feedback_law_cases,
)

EXAMPLES = 30


@pytest.mark.parametrize("name", ["partnr", "walls", "fading"])
def test_every_built_in_channel_keeps_its_laws(name: str) -> None:
    results = check_channel(make_channel(name), EXAMPLES)
    assert [r.law for r in results] == list(CHANNEL_LAWS)
    failed = {r.law: r.detail for r in results if r.verdict == "failed"}
    assert failed == {}
    waived = {r.law for r in results if r.verdict == "waived"}
    assert waived == set(make_channel(name).waives)


@pytest.mark.parametrize("mode", FEEDBACK_MODES)
@pytest.mark.parametrize("preset", ["original", "paper"])
def test_every_built_in_mode_keeps_its_laws(mode: FeedbackMode, preset: str) -> None:
    results = check_feedback(make_feedback(mode, preset), EXAMPLES)
    assert [r.law for r in results] == list(FEEDBACK_LAWS)
    assert {r.law: r.detail for r in results if r.verdict == "failed"} == {}
    waived = {r.law for r in results if r.verdict == "waived"}
    assert waived == ({"information_order"} if mode == "opaque" else set())


def test_the_built_ins_are_all_registered() -> None:
    assert set(CHANNELS.names()) >= {"partnr", "walls", "fading"}


class LateForLongTexts(PartnrChannel):
    """Broken: a longer message takes longer (a message may overtake an earlier one)."""

    name = "late-for-long-texts"

    def deliver(self, send: Send) -> Delivery:
        d = super().deliver(send)
        if not d.delivered:
            return d
        return Delivery(
            True, "delivered", d.recipient, d.partner_room, d.distance, d.text,
            woken=d.woken, delay=send.settings.latency + len(d.text),
        )  # fmt: skip


class BackToFront(PartnrChannel):
    """Broken: the range comparison is the wrong way round (only far partners hear)."""

    name = "back-to-front"

    def deliver(self, send: Send) -> Delivery:
        d = super().deliver(send)
        near = same_room(send.sender.room, send.recipient.room)
        if near or d.reason not in ("delivered", "out_of_range"):
            return d
        far = round(send.distance, 2) > send.settings.range
        woken = far and send.recipient.done
        delay = send.settings.latency if far else 0
        reason = "delivered" if far else "out_of_range"
        return replace(d, delivered=far, reason=reason, woken=woken, delay=delay)


def failures(model: Any) -> dict[str, str]:
    return {r.law: r.detail for r in check_channel(model, 40) if r.verdict == "failed"}


def test_a_channel_that_lets_short_texts_overtake_fails_fifo_with_a_shrunk_example() -> None:
    failed = failures(LateForLongTexts())
    assert list(failed) == ["fifo_per_pair"]
    detail = failed["fifo_per_pair"]
    # shrunk to the smallest overtaking: two characters, then one, sent at the same step
    assert "text='00'" in detail and "text='0'," in detail, detail
    assert "sent at 0 and 0" in detail, detail


def test_a_channel_whose_range_shrinks_fails_range_monotone() -> None:
    failed = failures(BackToFront())
    assert list(failed) == ["range_monotone"]
    assert "delivered at range" in failed["range_monotone"]


class Waiver(PartnrChannel):
    name = "waiver"
    waives: Mapping[str, str] = {"fifo_per_pair": "no latency here"}


def test_a_waived_law_is_skipped_by_declaration_with_its_reason() -> None:
    by_law = {r.law: r for r in check_channel(Waiver(), 5)}
    assert by_law["fifo_per_pair"].verdict == "waived"
    assert by_law["fifo_per_pair"].detail == "no latency here"
    assert all(r.verdict == "passed" for law, r in by_law.items() if law != "fifo_per_pair")


def test_law_cases_run_in_pytest_fail_and_skip() -> None:
    cases = {str(c): c for c in channel_law_cases(LateForLongTexts(), 40)}
    with pytest.raises(LawBroken, match="fifo_per_pair"):
        cases["fifo_per_pair"].run()
    cases["well_formed"].run()
    with pytest.raises(pytest.skip.Exception, match="no latency here"):
        {str(c): c for c in channel_law_cases(Waiver(), 5)}["fifo_per_pair"].run()


def test_a_waiver_must_name_a_law() -> None:
    from cpartnr.errors import CpartnrError

    class Typo(PartnrChannel):
        name = "typo"
        waives: Mapping[str, str] = {"fifo": "typo"}

    globals()["Typo"] = Typo  # reachable as module:attr
    with pytest.raises(CpartnrError, match="waives an unknown law 'fifo'"):
        make_channel(f"{__name__}:Typo")


class Boastful:
    """Broken: claims to refine causal but tells only sent or not."""

    name = "boastful"
    refines: FeedbackMode | None = "causal"
    waives: Mapping[str, str] = {}

    def observe(self, delivery: Delivery, *, range_m: float) -> tuple[str, MessageFeedback]:
        if delivery.delivered:
            return "Sent.", MessageFeedback("message_delivered", None)
        return "Not sent.", MessageFeedback("message_failed", None)


class Leaky(Boastful):
    """Broken: the kind tells the reason, the text does not."""

    name = "leaky"
    refines = None

    def observe(self, delivery: Delivery, *, range_m: float) -> tuple[str, MessageFeedback]:
        text, _ = super().observe(delivery, range_m=range_m)
        kinds = {"out_of_range": "out_of_range", "partner_done": "partner_done"}
        kind = "message_delivered" if delivery.delivered else "message_failed"
        return text, MessageFeedback(kinds.get(delivery.reason, kind), None)  # type: ignore[arg-type]


def test_a_mode_that_tells_less_than_it_claims_fails_information_order() -> None:
    failed = {r.law: r.detail for r in check_feedback(Boastful(), 40) if r.verdict == "failed"}
    assert list(failed) == ["information_order"]
    assert "causal tells them apart" in failed["information_order"]


def test_a_kind_that_tells_more_than_the_text_fails_kind_within_text() -> None:
    cases = feedback_law_cases(Leaky(), 40)
    failed = {c.law: r.detail for c in cases if (r := c.result()).verdict == "failed"}
    assert list(failed) == ["kind_within_text"]
