"""Setting uniforms on moderngl programs without tripping over ones the compiler optimised away."""

from __future__ import annotations

from typing import Any

import moderngl
import numpy as np

from engine.render.frame import gl_matrix


def set_uniform(program: moderngl.Program | moderngl.ComputeShader, name: str, value: Any) -> None:
    """Set uniform `name` if the program has it (drivers drop unused uniforms).

    Numpy (4, 4) and (3, 3) arrays are matrices in the mathematical convention (transposed for GL);
    other numpy arrays are written as packed float32 (arrays of vec3: shape (N, 3)).
    """
    uniform = program.get(name, None)
    if not isinstance(uniform, moderngl.Uniform):
        return
    if isinstance(value, np.ndarray):
        if value.shape in ((4, 4), (3, 3)):
            uniform.write(gl_matrix(value))
        else:
            uniform.write(np.ascontiguousarray(value, dtype="f4").tobytes())
    else:
        uniform.value = value
