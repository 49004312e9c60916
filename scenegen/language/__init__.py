"""Templated fetching instructions with controlled ambiguity (``scenegen instruct``)."""
from .frames import Frame, Ref, resolve
from .graph import SceneGraph
from .instruct import InstructConfig, instruct_dataset, instructions_for_scene

__all__ = ["Frame", "Ref", "resolve", "SceneGraph", "InstructConfig", "instruct_dataset",
           "instructions_for_scene"]
