"""The speech queue's policy: duplicates, supersession, staleness, ranking, interruption."""

from __future__ import annotations

from navaid_plugins.speech.messages import Message, Priority
from navaid_plugins.speech.policy import SpeechQueue


def msg(text: str, prio: Priority, key: str, t: float) -> Message:
    return Message(text=text, priority=prio, key=key, t_state=t, t_queued=t)


def queue() -> SpeechQueue:
    return SpeechQueue(repeat_s=5.0, max_age_safety_s=3.0, max_age_s=2.0, phrases_per_utterance=2)


def test_most_important_newest_first_joined_with_its_peers_and_the_rest_superseded():
    q = queue()
    q.offer(msg("chair ahead, two metres", Priority.INFO, "object:chair", 0.0), 0.0)
    q.offer(msg("doorway ahead, four metres", Priority.NAVIGATION, "object:doorway", 0.05), 0.05)
    q.offer(msg("turn left", Priority.NAVIGATION, "guidance", 0.1), 0.1)
    q.offer(msg("hallway ahead, six metres", Priority.NAVIGATION, "object:hallway", 0.0), 0.0)
    chosen, dropped = q.take(0.3)
    assert [m.text for m in chosen] == ["turn left", "doorway ahead, four metres"]
    assert {(d.message.text, d.reason) for d in dropped} == {
        ("chair ahead, two metres", "superseded"),
        ("hallway ahead, six metres", "superseded"),
    }
    assert len(q) == 0


def test_same_key_is_replaced_and_recent_text_is_a_duplicate():
    q = queue()
    assert q.offer(msg("obstacle ahead, two metres", Priority.NAVIGATION, "obstacle", 0.0), 0.0) == []
    dropped = q.offer(msg("obstacle ahead, one metre", Priority.SAFETY, "obstacle", 0.1), 0.1)
    assert [(d.message.text, d.reason) for d in dropped] == [("obstacle ahead, two metres", "superseded")]
    q.take(0.2)
    again = q.offer(msg("obstacle ahead, one metre", Priority.SAFETY, "obstacle", 1.0), 1.0)
    assert [d.reason for d in again] == ["duplicate"]
    assert q.offer(msg("obstacle ahead, one metre", Priority.SAFETY, "obstacle", 6.0), 6.0) == []


def test_stale_messages_are_dropped():
    q = queue()
    q.offer(msg("turn left", Priority.NAVIGATION, "guidance", 0.0), 0.0)
    q.offer(msg("obstacle ahead, one metre", Priority.SAFETY, "obstacle", 0.0), 0.0)
    chosen, dropped = q.take(2.5)
    assert [m.text for m in chosen] == ["obstacle ahead, one metre"]  # safety lives 3 s
    assert [(d.message.text, d.reason) for d in dropped] == [("turn left", "stale")]


def test_safety_interrupts_less_important_speech_and_older_news_of_the_same_key():
    q = queue()
    chair = [msg("chair ahead, two metres", Priority.INFO, "object:chair", 0.0)]
    q.offer(msg("turn left", Priority.NAVIGATION, "guidance", 0.0), 0.0)
    assert not q.interrupts(chair, played_s=0.1, min_play_s=1.0)
    q.offer(msg("obstacle ahead, one metre", Priority.SAFETY, "obstacle", 0.1), 0.1)
    assert q.interrupts(chair, played_s=0.1, min_play_s=1.0)
    stairway = [msg("stairway ahead, one metre", Priority.SAFETY, "object:stairway", 0.0)]
    assert not q.interrupts(stairway, played_s=5.0, min_play_s=1.0)  # another safety key waits
    older = [msg("obstacle ahead, one and a half metres", Priority.SAFETY, "obstacle", 0.0)]
    assert not q.interrupts(older, played_s=0.5, min_play_s=1.0)
    assert q.interrupts(older, played_s=1.0, min_play_s=1.0)


def test_safety_utterances_carry_only_safety_phrases():
    q = queue()
    q.offer(msg("turn left", Priority.NAVIGATION, "guidance", 0.2), 0.2)
    q.offer(msg("obstacle ahead, one metre", Priority.SAFETY, "obstacle", 0.0), 0.0)
    q.offer(msg("stairway ahead, one metre", Priority.SAFETY, "object:stairway", 0.1), 0.1)
    chosen, dropped = q.take(0.3)
    assert [m.text for m in chosen] == ["stairway ahead, one metre", "obstacle ahead, one metre"]
    assert [d.message.text for d in dropped] == ["turn left"]
