"""The symbolic resolver on hand-built scenes whose answers are known."""
from __future__ import annotations

import pytest

from lang_helpers import box_scene

from scenegen.language import Frame, Ref, SceneGraph, resolve
from scenegen.language.refexp import minimal_ref

SCENE = box_scene([
    ("o0", "mug", "red", "small", "tl", -0.10, 0.0),
    ("o1", "mug", "blue", "large", "tl", 0.10, 0.0),
    ("o2", "duck", "yellow", "medium", "tl", 0.0, 0.0),
    ("o3", "mug", "red", "large", "br", 0.0, 0.0),
    ("o4", "ball", "green", "small", "tl", -0.155, 0.105),
    ("o5", "book", "blue", "medium", "tl", 0.10, -0.10),
])
G = SceneGraph(SCENE)


@pytest.mark.parametrize("frame, expect", [
    (Frame("mug"), {"o0", "o1", "o3"}),
    (Frame("mug", color="red"), {"o0", "o3"}),
    (Frame("mug", not_color="red"), {"o1"}),
    (Frame("mug", size="large"), {"o1", "o3"}),
    (Frame("mug", color="red", source="tl"), {"o0"}),
    (Frame("mug", source="tl", position="leftmost"), {"o0"}),
    (Frame("mug", source="tl", position="rightmost"), {"o1"}),
    (Frame("duck", source="tl", position="middle"), {"o2"}),
    (Frame("ball", source="tl", position="corner"), {"o4"}),
    (Frame("mug", source="tl", position="corner"), set()),
    (Frame("mug", relation="left_of", landmarks=(Ref("duck"),)), {"o0"}),
    (Frame("mug", relation="right_of", landmarks=(Ref("duck"),)), {"o1"}),
    (Frame("mug", relation="behind", landmarks=(Ref("book"),)), {"o1"}),
    (Frame("book", relation="in_front_of", landmarks=(Ref("mug", "blue"),)), {"o5"}),
    (Frame("duck", relation="between", landmarks=(Ref("mug", "red"), Ref("mug", "blue"))), {"o2"}),
    (Frame("mug", relation="next_to", landmarks=(Ref("duck"),)), set()),  # 10 cm apart: not "next to"
    (Frame("mug", relation="near", landmarks=(Ref("duck"),)), {"o0", "o1"}),
    # A relation never crosses sources: the red mug in br is in front of nothing in tl.
    (Frame("mug", color="red", relation="in_front_of", landmarks=(Ref("ball"),)), {"o0"}),
    (Frame("mug", color="red", relation="right_of", landmarks=(Ref("ball"),)), set()),
])
def test_resolve(frame, expect):
    assert resolve(frame, G) == expect


def test_landmarks_are_existential_and_minimal_refs_are_unique():
    # "the mug left of the mug": the red tl mug is left of the blue one.
    assert resolve(Frame("mug", relation="left_of", landmarks=(Ref("mug"),)), G) == {"o0"}
    assert minimal_ref(G, "o2") == Ref("duck")
    assert minimal_ref(G, "o1") == Ref("mug", "blue")
    assert minimal_ref(G, "o0") == Ref("mug", size="small")  # the only small mug


def test_frame_round_trip_and_checks():
    f = Frame("duck", color="yellow", source="tl", relation="between",
              landmarks=(Ref("mug", "red"), Ref("mug", "blue")), destination="br")
    assert Frame.from_dict(f.to_dict()) == f
    with pytest.raises(ValueError, match="needs a known position and a source"):
        Frame("mug", position="leftmost")
    with pytest.raises(ValueError, match="needs 2 landmark"):
        Frame("mug", relation="between", landmarks=(Ref("duck"),))
    with pytest.raises(ValueError, match="surface needs its source"):
        Frame("mug", surface="row0")
