"""The player's inspector: an ImGui overlay on the running world, picking, and edits kept as USD.

- engine/inspector/overrides.py: edits as opinions in the stage's session layer (the world follows
  through the hot-reload reconciliation), undo, and ``Save overrides`` to ``<scene>.overrides.usda``;
- engine/inspector/picking.py: the entity-id pass run at click time and the selection's outline;
- engine/inspector/overlay.py: the panels (Dear ImGui, imgui-bundle), drawn after tone mapping;
- engine/inspector/imgui_gl.py: ImGui's draw lists drawn with moderngl.

Importing this package imports neither ImGui nor GL: the loader uses
:func:`engine.inspector.overrides.overrides_path`. See docs/inspector.md.
"""
