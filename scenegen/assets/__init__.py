"""World v2's object catalogue: real textured meshes from asset packages plus procedural objects."""
