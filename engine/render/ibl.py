"""Image-based light (compute): the environment's cube map, irradiance, prefiltered radiance and DFG.

Split sum (Karis 2013, "Real Shading in Unreal Engine 4"): the lighting pass reads

* **irradiance** as order-2 spherical harmonics (9 RGB coefficients; Ramamoorthi & Hanrahan 2001),
  projected on the GPU from a small level of the environment cube (shaders/ibl/sh_project.comp);
* **prefiltered radiance**: a cube map whose level k holds the environment convolved with the GGX
  lobe of perceptual roughness k / (levels - 1), by GGX importance sampling with filtered
  importance sampling (shaders/ibl/prefilter.comp); level 0 is the environment itself and is what
  the sky pass draws;
* **DFG**: a table of the split sum's scale and bias for the height-correlated Smith GGX BRDF, over
  NoV and roughness (shaders/ibl/dfg.comp); scale + bias is also the lobe's directional albedo that
  the multi-scatter energy compensation divides by.

The environment is the frame's EnvironmentData: a lat-long image (``TextureData``, OpenEXR /
UsdLux orientation, see shaders/common/cubemap.glsl) turned into a cube map on the GPU
(shaders/ibl/equirect_to_cube.comp), or a uniform radiance, for which the maps are exact constants
(a 1-texel cube and one SH coefficient) and nothing is computed. The image's own values are
filtered; the radiance factor (color * intensity) and the rotation are applied when the maps are
read, so animating them costs nothing.

Disk cache: the maps of an image environment, and the DFG table, are written to
``IBL.cache_dir`` (else ``$SPECULUM_CACHE_DIR``, else ``platformdirs.user_cache_dir("speculum")``
/ ``ibl``) as ``.npz`` files named by a BLAKE2b hash of: the image's pixels (shape, dtype and
bytes), the settings that shape the result, and the expanded source of the shaders that compute it
(so editing a shader invalidates its entries). A later start with the same environment and
settings loads the maps instead of computing them. Writes are atomic (a temporary file renamed).

Hot reload: the same digest of the sources (ShaderLibrary.digest) is part of what the pass compares
from frame to frame, so a saved IBL shader recomputes the maps in the running player. A save that
does not compile keeps the current maps (the error is logged and listed by ShaderLibrary.errors).
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import moderngl
import numpy as np

from engine import progress
from engine.components.effects import IBL, Lighting, Sky
from engine.components.render import TextureData
from engine.render.frame import EnvironmentData, FrameData
from engine.render.passes import Pass, RenderContext
from engine.render.shaders import LOCAL_SIZE, DefineValue, ShaderError

log = logging.getLogger(__name__)

EQUIRECT = "ibl/equirect_to_cube.comp"
PREFILTER = "ibl/prefilter.comp"
SH_PROJECT = "ibl/sh_project.comp"
DFG = "ibl/dfg.comp"
CUBE_IO = "ibl/cube_io.comp"
DOWNSAMPLE = "ibl/downsample.comp"
#: Published every frame: the DFG table (:class:`DfgTable`).
DFG_TABLE = "ibl.dfg"
#: Published when the frame has IBL or a Sky: the environment's maps and how to read them
#: (:class:`Environment`): what the sky draws.
ENVIRONMENT = "ibl.environment"
#: Published when the frame has IBL on: the same :class:`Environment`, as the light it gives.
ENVIRONMENT_LIGHT = "ibl.light"
#: Face edge of the environment level that the SH projection reads (a 32 x 32 x 6 cube: 6144
#: texels, plenty for a function of 9 coefficients).
SH_SIZE = 32
#: Filtered importance sampling's lod bias (shaders/ibl/prefilter.comp says why 0, not 1).
FIS_LOD_BIAS = 0.0
#: Most samples a texel of the rougher prefiltered levels takes (each level takes 4x the samples
#: of the level above, IBL.specular_samples at level 1: the work per level stays the same).
MAX_LEVEL_SAMPLES = 4096
#: Widest lat-long image uploaded, in face edges of the cube made from it: a lat-long 4x the face
#: edge wide has about the cube's texel density at the equator; twice that keeps detail for the
#: mip chain, and a larger image is first halved (2 x 2 means: its integral stays) on the CPU.
LATLONG_WIDTH_PER_FACE = 8
#: Bumped when the cache files' layout changes.
CACHE_FORMAT = 1
#: Environment variable naming the cache folder (tests point it at a temporary folder).
CACHE_ENV = "SPECULUM_CACHE_DIR"
#: Cosine-lobe convolution factors A_l of bands 0, 1, 2 (Ramamoorthi & Hanrahan 2001, eq. 8).
SH_BANDS = np.array([math.pi, 2.0 * math.pi / 3.0, math.pi / 4.0])
_BAND_OF = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
#: Y_00 = 1 / (2 sqrt(pi)).
_Y00 = 0.5 / math.sqrt(math.pi)


def cache_dir(settings: IBL) -> Path:
    """Where the maps of `settings` are cached (see the module docstring)."""
    if settings.cache_dir:
        return Path(settings.cache_dir)
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_cache_dir("speculum")) / "ibl"


def level_samples(samples: int, level: int) -> int:
    """GGX samples per texel of prefiltered level `level` (>= 1): 4x per level from `samples`."""
    return int(min(samples * 4 ** max(level - 1, 0), max(MAX_LEVEL_SAMPLES, samples)))


def uniform_sh() -> np.ndarray:
    """(9, 3) coefficients (irradiance / pi) of a uniform environment of radiance 1: the constant 1."""
    sh = np.zeros((9, 3))
    sh[0] = 1.0 / _Y00
    return sh


def irradiance_coefficients(radiance_sh: np.ndarray) -> np.ndarray:
    """(9, 3) radiance coefficients L_lm -> the coefficients of irradiance / pi, A_l L_lm / pi."""
    return radiance_sh * (SH_BANDS[_BAND_OF] / math.pi)[:, None]


@dataclass(slots=True, eq=False)
class EnvironmentMaps:
    """The environment as the lighting and sky passes read it.

    prefiltered: cube map, RGBA16F, `levels` mips from `size` texels; level k: perceptual roughness
    k / (levels - 1) (a uniform environment: 1 texel, 1 level). sh: (9, 3) float64 coefficients of
    irradiance / pi (shaders/common/sh.glsl). Values are those of the image, before
    EnvironmentData.radiance.
    """

    prefiltered: moderngl.TextureCube
    size: int
    levels: int
    sh: np.ndarray

    def release(self) -> None:
        self.prefiltered.release()


@dataclass(frozen=True, slots=True)
class DfgTable:
    """The DFG table: (size, size) RG32F texture of the split sum's scale and bias."""

    texture: moderngl.Texture
    size: int


@dataclass(frozen=True, slots=True)
class Environment:
    """The environment as a pass reads it: its maps, and the radiance factor (3,) and rotation
    (3, 3, world -> environment) to apply when reading them (EnvironmentData)."""

    maps: EnvironmentMaps
    radiance: np.ndarray
    from_world: np.ndarray


def environment_of(frame: FrameData) -> EnvironmentData:
    """The environment that lights `frame`: its EnvironmentData, else the Lighting ambient as a
    uniform one."""
    if frame.environment is not None:
        return frame.environment
    settings = frame.get(Lighting)
    assert settings is not None
    return EnvironmentData(radiance=float(settings.ambient) * np.asarray(settings.ambient_color, dtype=float))


@dataclass(slots=True)
class Precompute:
    """How the last environment (or DFG table) came to be: ``source`` is ``gpu`` (computed),
    ``cache`` (loaded from disk) or ``uniform`` (nothing to compute); seconds of wall time,
    including the GPU's (ctx.finish)."""

    source: str
    seconds: float
    key: str = ""


class IBLPass(Pass):
    """Keeps the environment maps and the DFG table of the frame's settings up to date.

    The work happens only when the environment (its key, image object or version) or the settings
    that shape the maps change. With IBL off but a Sky on, the maps are made with the default IBL
    settings (the sky needs the cube); with neither, only the DFG table is kept (the lighting pass
    always reads it).
    """

    name = "ibl"
    settings = IBL
    always = True  # the DFG table, and the sky's cube, are needed with IBL off too
    writes = (DFG_TABLE, ENVIRONMENT, ENVIRONMENT_LIGHT)

    def __init__(self, gpu: RenderContext) -> None:
        super().__init__(gpu)
        #: The current environment maps (None before the first frame).
        self.maps: EnvironmentMaps | None = None
        #: The DFG table: (size, size) RG32F, scale and bias (None before the first frame).
        self.dfg: moderngl.Texture | None = None
        self.dfg_size = 0
        #: What the last environment change cost (None before the first).
        self.last_environment: Precompute | None = None
        #: What the last DFG table change cost.
        self.last_dfg: Precompute | None = None
        self._env_identity: tuple[object, ...] | None = None
        self._dfg_identity: tuple[object, ...] | None = None
        self._hashes: dict[tuple[int, int], str] = {}

    def run(self, frame: FrameData) -> None:
        on = frame.get(IBL)
        settings = on if on is not None else IBL()
        self._ensure_dfg(settings)
        assert self.dfg is not None
        self.publish(DFG_TABLE, DfgTable(self.dfg, self.dfg_size))
        if on is None and frame.get(Sky) is None:
            return
        env = environment_of(frame)
        self._ensure_environment(env, settings)
        if self.maps is None:
            return
        radiance, from_world = np.asarray(env.radiance, dtype=float), np.asarray(env.from_world, dtype=float)
        published = Environment(self.maps, radiance, from_world)
        self.publish(ENVIRONMENT, published)
        if on is not None:
            self.publish(ENVIRONMENT_LIGHT, published)

    # -- DFG ------------------------------------------------------------------------------------

    def _ensure_dfg(self, settings: IBL) -> None:
        defines: dict[str, DefineValue] = {"SAMPLES": settings.dfg_samples}
        sources = self.shaders.digest([(DFG, defines)])
        identity = (settings.dfg_size, settings.dfg_samples, sources)
        if identity == self._dfg_identity and self.dfg is not None:
            return
        t0 = time.perf_counter()
        size = settings.dfg_size
        key = self._key("dfg", sources, size)
        texture = self.ctx.texture((size, size), 2, dtype="f4")
        texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        texture.repeat_x = False
        texture.repeat_y = False
        cached = self._load(settings, key)
        if cached is not None and cached["dfg"].shape == (size, size, 2):
            texture.write(np.ascontiguousarray(cached["dfg"], dtype=np.float32).tobytes())
            source = "cache"
        else:
            try:
                shader = self.shaders.compute(DFG, defines)
            except ShaderError as exc:
                texture.release()
                if self.dfg is None:
                    raise
                self._dfg_identity = identity  # not again until the next save
                log.error("DFG table: %s; keeping the current table", exc)
                return
            self.gpu.dispatch(shader, (size, size), images=[(texture, False, True, 0)])
            source = "gpu"
            if settings.cache:
                table = np.frombuffer(texture.read(), dtype=np.float32).reshape(size, size, 2)
                self._save(settings, key, dfg=table)
        if self.dfg is not None:
            self.dfg.release()
        self.dfg, self.dfg_size, self._dfg_identity = texture, size, identity
        self.ctx.finish()
        self.last_dfg = Precompute(source, time.perf_counter() - t0, key)

    def read_dfg(self) -> np.ndarray:
        """(size, size, 2) float32 DFG table, row j = roughness j / (size - 1), column i = NoV (i + 0.5) / size."""
        assert self.dfg is not None
        return np.frombuffer(self.dfg.read(), dtype=np.float32).reshape(self.dfg_size, self.dfg_size, 2).copy()

    # -- environment ----------------------------------------------------------------------------

    def _ensure_environment(self, env: EnvironmentData, settings: IBL) -> None:
        texture = env.texture
        if texture is None:
            identity: tuple[object, ...] = ("uniform",)
        else:
            identity = (
                env.key,
                id(texture),
                texture.version,
                settings.specular_size,
                settings.specular_levels,
                settings.specular_samples,
                self.shaders.digest(self._programs(settings).values()),
            )
        if identity == self._env_identity and self.maps is not None:
            return
        t0 = time.perf_counter()
        if texture is None:
            maps, source, key = self._uniform(), "uniform", ""
        else:
            try:
                maps, source, key = self._image(texture, settings)
            except ShaderError as exc:
                if self.maps is None:
                    raise
                self._env_identity = identity  # not again until the next save
                log.error("environment maps: %s; keeping the current maps", exc)
                return
        if self.maps is not None:
            self.maps.release()
        self.maps, self._env_identity = maps, identity
        self.ctx.finish()
        self.last_environment = Precompute(source, time.perf_counter() - t0, key)
        log.debug("environment maps (%s) in %.3f s", source, self.last_environment.seconds)

    def _uniform(self) -> EnvironmentMaps:
        cube = self.ctx.texture_cube((1, 1), 4, dtype="f2")
        one = np.ones(4, dtype=np.float16).tobytes()
        for face in range(6):
            cube.write(face, one)
        cube.filter = (moderngl.NEAREST, moderngl.NEAREST)  # a constant: filtering could only blur 1.0 by an ulp
        return EnvironmentMaps(cube, 1, 1, uniform_sh())

    def _image(self, texture: TextureData, settings: IBL) -> tuple[EnvironmentMaps, str, str]:
        size, levels = settings.specular_size, settings.specular_levels
        programs = self._programs(settings)
        key = self._key("env", self.shaders.digest(programs.values()), self._pixel_hash(texture), size, levels)
        cached = self._load(settings, key)
        if cached is not None:
            try:
                return self._from_cache(cached, size, levels), "cache", key
            except (KeyError, ValueError) as error:
                log.warning("IBL cache entry %s is unusable (%s); recomputing", key, error)
        maps = self._compute(texture, settings, programs)
        if settings.cache:
            self._save(settings, key, texels=self._cube_to_array(maps), sh=maps.sh)
        return maps, "gpu", key

    def _programs(self, settings: IBL) -> dict[str, tuple[str, dict[str, DefineValue]]]:
        base: dict[str, DefineValue] = {}
        return {
            "equirect": (EQUIRECT, base),
            "prefilter": (PREFILTER, {**base, "LOD_BIAS": FIS_LOD_BIAS, "SAMPLES": settings.specular_samples}),
            "sh": (SH_PROJECT, base),
            "downsample": (DOWNSAMPLE, base),
        }

    def _compute(
        self, texture: TextureData, settings: IBL, programs: dict[str, tuple[str, dict[str, DefineValue]]]
    ) -> EnvironmentMaps:
        ctx = self.ctx
        size, levels = settings.specular_size, settings.specular_levels
        latlong = _upload_latlong(ctx, texture, max_width=LATLONG_WIDTH_PER_FACE * size)
        env = ctx.texture_cube((size, size), 4, dtype="f2")
        out: moderngl.TextureCube | None = None
        task = progress.Task("image-based light", levels + 2, "steps")
        try:
            # 1. lat-long -> cube level 0, then its mip chain (weighted by solid angle: downsample.comp).
            width = latlong.size[0]
            self.gpu.dispatch(
                self.shaders.compute(*programs["equirect"]), (size, size),
                textures=[("u_latlong", latlong)], images=[(env, False, True, 0)],
                uniforms={"u_lod": max(0.0, math.log2(width / (math.pi * size)))}, layers=6,
            )
            env_levels = int(math.log2(size)) + 1
            env.build_mipmaps()  # allocates the chain; the levels are then overwritten
            shader = self.shaders.compute(*programs["downsample"])
            for level in range(1, env_levels):
                edge = max(size >> level, 1)
                images = [(env, True, False, level - 1), (env, False, True, level)]
                self.gpu.dispatch(shader, (edge, edge), images=images, layers=6)
            env.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            ctx.finish()  # (so that the progress says what the GPU has done, not what it was given)
            task.advance(note="cube map")

            # 2. prefiltered levels.
            out = _cube_with_levels(ctx, size, levels)
            shader = self.shaders.compute(*programs["prefilter"])
            for level in range(levels):
                edge = max(size >> level, 1)
                self.gpu.dispatch(
                    shader, (edge, edge), textures=[("u_env", env)], images=[(out, False, True, level)],
                    uniforms={
                        "u_env_size": float(size),
                        "u_env_max_lod": float(env_levels - 1),
                        "u_roughness": level / (levels - 1),
                        "u_samples": level_samples(settings.specular_samples, level),
                    },
                    layers=6,
                )
                ctx.finish()
                task.advance(note=f"prefiltered level {level}")

            # 3. irradiance SH from a small level of the environment.
            sh_level = max(0, int(math.log2(size)) - int(math.log2(SH_SIZE)))
            edge = max(size >> sh_level, 1)
            groups = math.ceil(edge / LOCAL_SIZE)
            count = groups * groups * 6  # one partial sum per work group (sh_project.comp)
            partials = ctx.buffer(reserve=count * 10 * 16)
            try:
                partials.bind_to_storage_buffer(0)
                self.gpu.dispatch(
                    self.shaders.compute(*programs["sh"]), (edge, edge), textures=[("u_env", env)],
                    uniforms={"u_level": sh_level, "u_size": edge}, layers=6,
                )
                sums = np.frombuffer(partials.read(), dtype=np.float32).reshape(count, 10, 4)[..., :3]
            finally:
                partials.release()
            total = sums.astype(np.float64).sum(axis=0)
            radiance_sh = total[:9] * (4.0 * math.pi / total[9, 0])
            task.advance(note="irradiance")
        except BaseException:
            if out is not None:  # a program that did not compile, say
                out.release()
            raise
        finally:
            task.finish()
            env.release()
            latlong.release()
        return EnvironmentMaps(out, size, levels, irradiance_coefficients(radiance_sh))

    def read_environment(self) -> list[np.ndarray]:
        """The prefiltered levels as float32 arrays (6, edge, edge, 4), face order +X -X +Y -Y +Z -Z,
        row y = the face image's t (for tests and tools)."""
        assert self.maps is not None
        packed = self._cube_to_array(self.maps)
        return _unpack_levels(packed, self.maps.size, self.maps.levels)

    def _cube_to_array(self, maps: EnvironmentMaps) -> np.ndarray:
        """All levels of maps.prefiltered as packed half floats, (texels, 2) uint32 (cube_io.comp's layout)."""
        total = _texel_count(maps.size, maps.levels)
        buffer = self.ctx.buffer(reserve=total * 8)
        try:
            self._cube_io(maps.prefiltered, maps.size, maps.levels, buffer, to_buffer=True)
            return np.frombuffer(buffer.read(), dtype=np.uint32).reshape(total, 2).copy()
        finally:
            buffer.release()

    def _from_cache(self, cached: dict[str, np.ndarray], size: int, levels: int) -> EnvironmentMaps:
        texels = np.ascontiguousarray(cached["texels"], dtype=np.uint32)
        sh = np.asarray(cached["sh"], dtype=np.float64)
        if texels.shape != (_texel_count(size, levels), 2) or sh.shape != (9, 3):
            raise ValueError(f"shapes {texels.shape} and {sh.shape} do not match the settings")
        cube = _cube_with_levels(self.ctx, size, levels)
        buffer = self.ctx.buffer(texels.tobytes())
        try:
            self._cube_io(cube, size, levels, buffer, to_buffer=False)
        finally:
            buffer.release()
        return EnvironmentMaps(cube, size, levels, sh)

    def _cube_io(
        self, cube: moderngl.TextureCube, size: int, levels: int, buffer: moderngl.Buffer, to_buffer: bool
    ) -> None:
        shader = self.shaders.compute(CUBE_IO, {"TO_BUFFER": to_buffer})
        buffer.bind_to_storage_buffer(0)
        offset = 0
        for level in range(levels):
            edge = max(size >> level, 1)
            images = [(cube, to_buffer, not to_buffer, level)]
            self.gpu.dispatch(shader, (edge, edge), images=images, uniforms={"u_offset": offset}, layers=6)
            offset += 6 * edge * edge

    # -- keys and the disk cache ----------------------------------------------------------------

    def _pixel_hash(self, texture: TextureData) -> str:
        memo = (id(texture), texture.version)
        found = self._hashes.get(memo)
        if found is None:
            pixels = np.ascontiguousarray(texture.pixels)
            h = hashlib.blake2b(digest_size=16)
            h.update(f"{pixels.shape}{pixels.dtype.str}".encode())
            h.update(pixels.data)
            found = h.hexdigest()
            self._hashes = {memo: found}  # the current environment only
        return found

    @staticmethod
    def _key(kind: str, *parts: object) -> str:
        h = hashlib.blake2b(digest_size=16)
        h.update(repr((CACHE_FORMAT, kind, *parts)).encode())
        return f"{kind}-{h.hexdigest()}"

    @staticmethod
    def _load(settings: IBL, key: str) -> dict[str, np.ndarray] | None:
        if not settings.cache:
            return None
        path = cache_dir(settings) / f"{key}.npz"
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                return {name: data[name] for name in data.files}
        except (OSError, ValueError) as error:
            log.warning("cannot read IBL cache %s (%s); recomputing", path, error)
            return None

    @staticmethod
    def _save(settings: IBL, key: str, **arrays: np.ndarray) -> None:
        folder = cache_dir(settings)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{key}.", suffix=".npz", dir=folder)
            with os.fdopen(fd, "wb") as f:
                np.savez(f, **arrays)  # type: ignore[arg-type]
            os.replace(tmp, folder / f"{key}.npz")
        except OSError as error:
            log.warning("cannot write the IBL cache in %s (%s); maps are recomputed next start", folder, error)

    def release(self) -> None:
        if self.maps is not None:
            self.maps.release()
            self.maps = None
        if self.dfg is not None:
            self.dfg.release()
            self.dfg = None
        self._env_identity = self._dfg_identity = None


def _texel_count(size: int, levels: int) -> int:
    return sum(6 * max(size >> level, 1) ** 2 for level in range(levels))


def _unpack_levels(packed: np.ndarray, size: int, levels: int) -> list[np.ndarray]:
    halves = packed.view(np.float16).reshape(-1, 4).astype(np.float32)
    out, offset = [], 0
    for level in range(levels):
        edge = max(size >> level, 1)
        n = 6 * edge * edge
        out.append(halves[offset : offset + n].reshape(6, edge, edge, 4))
        offset += n
    return out


def _cube_with_levels(ctx: moderngl.Context, size: int, levels: int) -> moderngl.TextureCube:
    """An RGBA16F cube map of `levels` allocated mip levels from `size` texels, trilinear."""
    cube = ctx.texture_cube((size, size), 4, dtype="f2")
    cube.build_mipmaps(0, levels - 1)  # allocates the levels (contents are written next)
    cube.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR) if levels > 1 else (moderngl.LINEAR, moderngl.LINEAR)
    return cube


def _upload_latlong(ctx: moderngl.Context, texture: TextureData, max_width: int) -> moderngl.Texture:
    """The lat-long image as an RGB32F texture (full float range: a sun can exceed half floats),
    rows flipped to GL's order, mipmapped, repeating in s (longitude) and clamped in t; halved
    while wider than `max_width`."""
    pixels = np.asarray(texture.pixels)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    if pixels.ndim != 3 or not 1 <= pixels.shape[2] <= 4:
        raise ValueError(f"environment pixels must be (H, W, C) with C in 1..4, got shape {pixels.shape}")
    if np.issubdtype(pixels.dtype, np.integer):
        values = pixels.astype(np.float32) / float(np.iinfo(pixels.dtype).max)
        if texture.srgb:
            values = _srgb_to_linear(values)
    else:
        values = np.nan_to_num(pixels.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    rgb = values[..., :3] if values.shape[2] >= 3 else np.repeat(values[..., :1], 3, axis=2)
    rgb = np.maximum(rgb, 0.0)
    while rgb.shape[1] > max_width and rgb.shape[0] % 2 == 0 and rgb.shape[1] % 2 == 0:
        h, w = rgb.shape[:2]
        rgb = rgb.reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))
    rgb = np.ascontiguousarray(rgb[::-1], dtype=np.float32)
    h, w = rgb.shape[:2]
    latlong = ctx.texture((w, h), 3, rgb.tobytes(), dtype="f4")
    latlong.build_mipmaps()
    latlong.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    latlong.repeat_x = True
    latlong.repeat_y = False
    return latlong


def _srgb_to_linear(x: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding of values in [0, 1] (an 8-bit sky image)."""
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)
