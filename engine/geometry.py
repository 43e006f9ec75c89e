"""CPU mesh builders: spheres, planes and boxes as MeshData.

All meshes are centred on the origin, in metres, with float32 (N, 3) positions and unit normals,
float32 (N, 2) uvs (v up, (0, 0) at the bottom left of the texture) and uint32 (M, 3) triangles
wound counter-clockwise seen from the side their normal points to (OpenGL's default front face).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from engine.components.render import MeshData


def uv_sphere(radius: float = 1.0, segments: int = 32, rings: int = 16) -> MeshData:
    """Sphere of `radius` metres: `segments` slices around +Y, `rings` stacks from pole to pole.

    (rings + 1) * (segments + 1) vertices (the seam column is duplicated for its uvs);
    2 * segments * (rings - 1) triangles (one per segment at each pole cap).
    """
    if radius <= 0:
        raise ValueError(f"radius must be > 0, got {radius}")
    if segments < 3 or rings < 2:
        raise ValueError(f"need segments >= 3 and rings >= 2, got {segments}, {rings}")
    theta = np.linspace(0.0, np.pi, rings + 1)  # polar angle from +Y
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)  # azimuth
    t, p = np.meshgrid(theta, phi, indexing="ij")  # (rings + 1, segments + 1)
    # Azimuth phi runs from +Z towards +X: seen from outside, column j + 1 is to the right of column j
    # and ring i + 1 below ring i, which fixes the counter-clockwise order of the triangles below.
    normals = np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], axis=-1).reshape(-1, 3)
    # Snap the poles exactly (sin(pi) is 1.2e-16, not 0).
    normals[: segments + 1] = (0.0, 1.0, 0.0)
    normals[-(segments + 1) :] = (0.0, -1.0, 0.0)
    uvs = np.stack([p / (2.0 * np.pi), 1.0 - t / np.pi], axis=-1).reshape(-1, 2)

    def vid(i: int, j: int) -> int:
        return i * (segments + 1) + j

    triangles: list[tuple[int, int, int]] = []
    for i in range(rings):
        for j in range(segments):
            a, b = vid(i, j), vid(i, j + 1)  # upper edge (towards +Y)
            c, d = vid(i + 1, j), vid(i + 1, j + 1)  # lower edge
            if i != 0:
                triangles.append((a, c, b))
            if i != rings - 1:
                triangles.append((b, c, d))
    return MeshData(
        positions=(normals * radius).astype(np.float32),
        normals=normals.astype(np.float32),
        indices=np.asarray(triangles, dtype=np.uint32),
        uvs=uvs.astype(np.float32),
    )


def plane(size: float = 1.0) -> MeshData:
    """Square of `size` metres in the XZ plane, normal +Y, two triangles."""
    if size <= 0:
        raise ValueError(f"size must be > 0, got {size}")
    h = size / 2.0
    positions = np.array([[-h, 0, -h], [-h, 0, h], [h, 0, h], [h, 0, -h]], dtype=np.float32)
    normals = np.tile(np.array([0, 1, 0], dtype=np.float32), (4, 1))
    uvs = np.array([[0, 1], [0, 0], [1, 0], [1, 1]], dtype=np.float32)
    indices = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
    return MeshData(positions=positions, normals=normals, indices=indices, uvs=uvs)


def box(size: float | Sequence[float] = 1.0) -> MeshData:
    """Axis-aligned box of `size` metres (one edge length, or (x, y, z)); 24 vertices, flat normals."""
    extent = np.broadcast_to(np.asarray(size, dtype=np.float64), (3,))
    if np.any(extent <= 0):
        raise ValueError(f"size must be > 0 on every axis, got {tuple(extent)}")
    half = extent / 2.0
    positions: list[np.ndarray] = []
    normals: list[np.ndarray] = []
    uvs: list[tuple[float, float]] = []
    indices: list[tuple[int, int, int]] = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            # (u, v) tangent axes such that u x v = n, so corners listed (u, v) CCW face along n.
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v = np.cross(n, u)
            base = len(positions)
            for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                positions.append((n + su * u + sv * v) * half)
                normals.append(n)
                uvs.append(((su + 1) / 2, (sv + 1) / 2))
            indices += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return MeshData(
        positions=np.asarray(positions, dtype=np.float32),
        normals=np.asarray(normals, dtype=np.float32),
        indices=np.asarray(indices, dtype=np.uint32),
        uvs=np.asarray(uvs, dtype=np.float32),
    )
