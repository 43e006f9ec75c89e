"""The renderer behind RenderSystem: GL context, shader library, resource caches, one module per pass.

Public entry points: :class:`~engine.render.renderer.Renderer`, :class:`~engine.render.frame.FrameData`,
:func:`~engine.render.gpu.create_context`, :class:`~engine.render.shaders.ShaderLibrary`.
Importing this package does not import moderngl-dependent modules eagerly.
"""
