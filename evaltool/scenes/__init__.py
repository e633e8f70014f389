"""Scenes: triangle meshes with labelled object instances; loaders, the procedural generator, export."""
