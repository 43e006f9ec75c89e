"""Shared fixtures."""

from __future__ import annotations

from collections.abc import Iterator

import moderngl
import pytest

from engine.render.gpu import create_context


@pytest.fixture(scope="session")
def gl_ctx() -> Iterator[moderngl.Context]:
    """One headless OpenGL 4.3+ context (EGL; Mesa llvmpipe on CPU) for the whole test session."""
    ctx = create_context()
    yield ctx
    ctx.release()
