"""Phrases, priorities and change detection of the speech composer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navaid import CaneStatus, Frame, Guidance, Intrinsics, Obstacle, SceneObject, State
from navaid_plugins.speech.messages import MessageComposer, Priority, distance_words, place_phrase

INTR = Intrinsics(8, 6, 5.0, 5.0, 4.0, 3.0)


def state(i: int, obstacles=None, objects=None, guidance=None, cane=None) -> State:
    s = State(Frame(index=i, timestamp=i / 30, intrinsics=INTR), t_received=100.0 + i / 30)
    s.obstacles, s.objects, s.guidance, s.cane = obstacles, objects, guidance, cane
    return s


def obstacle(distance: float, bearing_deg: float) -> Obstacle:
    return Obstacle(np.zeros(3), np.zeros((4, 2)), 0.8, distance, math.radians(bearing_deg))


def thing(label: str, distance: float, bearing_deg: float = 0.0) -> SceneObject:
    return SceneObject(label, 0.9, np.zeros(3), np.ones(3), distance, math.radians(bearing_deg))


@pytest.mark.parametrize(
    "metres, words",
    [(0.4, "half a metre"), (1.0, "one metre"), (1.1, "one metre"), (1.5, "one and a half metres"), (2.0, "two metres"), (3.2, "three metres"), (27, "27 metres")],
)
def test_distance_words(metres, words):
    assert distance_words(metres) == words


def test_place_phrases():
    assert place_phrase("obstacle", 1.0, math.radians(30)) == "obstacle ahead, one metre, left"
    assert place_phrase("stairway", 3.0, 0.0) == "stairway ahead, three metres"
    assert place_phrase("chair", 2.0, math.radians(-80)) == "chair on the right, two metres"


def composer() -> MessageComposer:
    return MessageComposer(safety_distance=1.5, obstacle_range=3.0, object_range=6.0, key_interval=2.0)


def test_messages_only_on_change_with_priorities():
    c = composer()
    first = c.compose(state(0, obstacles=[obstacle(2.5, 0), obstacle(1.0, 30)], objects=[thing("stairway", 3.0), thing("ground", 0.5)]), now=1.0)
    assert {(m.key, m.text, m.priority) for m in first} == {
        ("obstacle", "obstacle ahead, one metre, left", Priority.SAFETY),
        ("object:stairway", "stairway ahead, three metres", Priority.NAVIGATION),
    }
    assert all(m.t_state == pytest.approx(100.0) for m in first)
    assert c.compose(state(1, obstacles=[obstacle(1.05, 28)], objects=[thing("stairway", 3.1)]), now=1.1) == []
    # the stairway got nearer but within key_interval and not more urgent: not yet
    assert c.compose(state(2, obstacles=[obstacle(1.0, 30)], objects=[thing("stairway", 2.0)]), now=1.5) == []
    later = c.compose(state(3, obstacles=[obstacle(1.0, 30)], objects=[thing("stairway", 2.0)]), now=3.2)
    assert [m.text for m in later] == ["stairway ahead, two metres"]
    # crossing into the safety distance is said at once
    urgent = c.compose(state(4, obstacles=[obstacle(1.0, 30)], objects=[thing("stairway", 1.0)]), now=3.3)
    assert [(m.text, m.priority) for m in urgent] == [("stairway ahead, one metre", Priority.SAFETY)]


def test_gone_then_back_is_announced_again():
    c = composer()
    assert len(c.compose(state(0, obstacles=[obstacle(1.0, 0)]), now=0.0)) == 1
    assert c.compose(state(1, obstacles=[]), now=0.1) == []
    assert [m.text for m in c.compose(state(2, obstacles=[obstacle(1.0, 0)]), now=0.2)] == ["obstacle ahead, one metre"]


def test_guidance_and_cane_mode_changes():
    c = composer()
    assert c.compose(state(0, cane=CaneStatus("passive", "startup")), now=0.0) == []  # the initial mode is not news
    g = Guidance(heading=0.0, source="t", instruction="turn left")
    msgs = c.compose(state(1, guidance=g, cane=CaneStatus("active", "guidance")), now=0.1)
    assert [(m.key, m.text) for m in msgs] == [("guidance", "turn left"), ("cane", "cane active")]
    assert c.compose(state(2, guidance=g, cane=CaneStatus("active", "guidance")), now=0.2) == []
    msgs = c.compose(state(3, guidance=g, cane=CaneStatus("passive", "link-fault")), now=0.3)
    assert [(m.text, m.priority) for m in msgs] == [("cane fault, white cane mode", Priority.SAFETY)]
    msgs = c.compose(state(4, guidance=Guidance(0.0, "t", arrived=True), cane=CaneStatus("passive", "link-fault")), now=0.4)
    assert [m.text for m in msgs] == ["you have arrived"]


def test_a_cane_already_active_when_first_seen_is_announced():
    c = composer()
    assert [m.text for m in c.compose(state(0, cane=CaneStatus("active", "guidance")), now=0.0)] == ["cane active"]
