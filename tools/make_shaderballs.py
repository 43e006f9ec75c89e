"""Write scenes/shaderballs.usda and its assets: the seed's demo, five shader balls on a metal floor.

    .venv/bin/python tools/make_shaderballs.py [OUT_DIR]     # default: scenes/

Everything is procedural (numpy) and seeded, so running this again rewrites the same files:

- ``shaderballs/shaderball.usdc``: the shader ball mesh (binary, referenced by the .usda): a
  sphere shell on a short pedestal with a band cut out of the shell around a tilted axis, so the
  inner core shows (the classic material-preview shape). One Mesh, three GeomSubsets: ``Shell``
  (outer surface, the cut's lips and the inner surface; it takes the ball's material), ``Core`` and
  ``Base`` (a neutral grey material). UVs wrap the ball twice around and once pole to pole, so a
  texture tile covers about 1.4 m x 1.4 m of the shell.
- ``shaderballs/textures/<material>_{albedo,metallic,roughness,normal}.png``: 512 x 512 tileable
  maps for varnished wood floor, aluminium (brushed), rusted iron, gold, brick wall, and the floor's
  aluminium tread plate. Albedo is sRGB (metals: their F0 reflectance), the others raw; normal maps
  are tangent space, OpenGL convention (+Y = +v, up the image), read with scale 2 and bias -1.
- ``shaderballs/sky.exr``: a 1024 x 512 half-float lat-long sky (Preetham, Shirley and Smits, "A
  Practical Analytic Model for Daylight", SIGGRAPH 1999, turbidity 2.5) with a sun disc and a
  ground below the horizon, scaled so the sky lights a horizontal surface with about a quarter of
  the sun's illuminance; OpenEXR lat-long orientation (UsdLux DomeLight's).
- ``shaderballs.usda``: the balls left to right (wood, aluminium, rusted iron, gold, brick) as
  instances of one class prim (so they share one mesh), the floor, a fixed camera, a DistantLight
  sun matching the sky's sun, and a DomeLight with the sky.

Units: metres, Y up. Materials are UsdPreviewSurface with UsdUVTexture inputs (sourceColorSpace
sRGB for albedo, raw for the rest) reading ``st`` through a UsdPrimvarReader_float2 whose varname is
the material interface input ``inputs:frame:stPrimvarName``; the floor scales its UVs with a UsdTransform2d.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / "scenes"
SIZE = 512  # texture side, pixels
SKY_SIZE = (1024, 512)  # lat-long sky, width x height

#: ball prim name -> material name, left to right
BALLS = [("Wood", "wood"), ("Aluminium", "aluminium"), ("RustedIron", "rusted_iron"), ("Gold", "gold"),
         ("Brick", "brick")]
SPACING = 1.25  # metres between ball centres
SUN_ELEVATION = 38.0  # degrees above the horizon
SUN_AZIMUTH = 35.0  # degrees from +Z toward +X: the sun is in front, to the right of the camera
SUN_ILLUMINANCE = 3.0  # DistantLight intensity (the engine's default scale)
SKY_TO_SUN = 0.25  # sky irradiance on a horizontal plane / sun illuminance on it
TURBIDITY = 2.5


# -- tileable noise -----------------------------------------------------------------------------


def value_noise(rng: np.random.Generator, cells_x: int, cells_y: int, size: int = SIZE) -> np.ndarray:
    """(size, size) periodic value noise in [0, 1]: random values on a cells_y x cells_x lattice,
    interpolated with the quintic fade 6t^5 - 15t^4 + 10t^3 (Perlin, "Improving Noise", 2002)."""
    grid = rng.random((cells_y, cells_x))

    def axis(cells: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.arange(size) * cells / size
        i0 = np.floor(x).astype(int)
        f = x - i0
        return i0 % cells, (i0 + 1) % cells, f * f * f * (f * (f * 6 - 15) + 10)

    x0, x1, fx = axis(cells_x)
    y0, y1, fy = axis(cells_y)
    top = grid[y0][:, x0] * (1 - fx) + grid[y0][:, x1] * fx
    bottom = grid[y1][:, x0] * (1 - fx) + grid[y1][:, x1] * fx
    return np.asarray(top * (1 - fy)[:, None] + bottom * fy[:, None])


def fbm(rng: np.random.Generator, cells_x: int, cells_y: int | None = None, octaves: int = 5,
        gain: float = 0.5) -> np.ndarray:
    """Fractal sum of `octaves` value-noise octaves (each twice the cells of the last), in [0, 1]."""
    cells_y = cells_x if cells_y is None else cells_y
    total = np.zeros((SIZE, SIZE))
    weight, norm = 1.0, 0.0
    for o in range(octaves):
        cx, cy = min(cells_x << o, SIZE), min(cells_y << o, SIZE)
        total += weight * value_noise(rng, cx, cy)
        norm += weight
        weight *= gain
    return total / norm


def worley(rng: np.random.Generator, cells: int) -> np.ndarray:
    """(SIZE, SIZE) distance to the nearest of one jittered point per cell, periodic, in cells."""
    points = rng.random((cells, cells, 2))
    y, x = (np.mgrid[0:SIZE, 0:SIZE] + 0.5) * cells / SIZE
    cx, cy = np.floor(x).astype(int), np.floor(y).astype(int)
    best = np.full((SIZE, SIZE), np.inf)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            nx, ny = cx + dx, cy + dy
            p = points[ny % cells, nx % cells]
            d = np.hypot(nx + p[..., 0] - x, ny + p[..., 1] - y)
            best = np.minimum(best, d)
    return best


def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return np.asarray(t * t * (3 - 2 * t))


def uv_grid() -> tuple[np.ndarray, np.ndarray]:
    """(u, v) of every pixel centre: u to the right, v up (row 0 is the top, v near 1)."""
    y, x = np.mgrid[0:SIZE, 0:SIZE] + 0.5
    return x / SIZE, 1.0 - y / SIZE


def normal_map(height: np.ndarray, strength: float) -> np.ndarray:
    """(SIZE, SIZE, 3) tangent-space unit normals of `height` (in texels x strength), periodic
    central differences; +X along +u, +Y along +v (up the image), +Z out of the surface."""
    du = (np.roll(height, -1, axis=1) - np.roll(height, 1, axis=1)) * 0.5 * strength
    dv = -(np.roll(height, -1, axis=0) - np.roll(height, 1, axis=0)) * 0.5 * strength  # rows run down
    n = np.stack([-du, -dv, np.ones_like(height)], axis=-1)
    return np.asarray(n / np.linalg.norm(n, axis=-1, keepdims=True))


def srgb(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding of linear values in [0, 1]."""
    c = np.clip(linear, 0.0, 1.0)
    return np.asarray(np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055))


def mix(a: np.ndarray | tuple[float, ...], b: np.ndarray | tuple[float, ...], t: np.ndarray) -> np.ndarray:
    """Per-pixel lerp of colours or values; `t` (H, W)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim == 1 or b.ndim == 1 or (a.ndim == 3 or b.ndim == 3):
        t = t[..., None]
    return np.asarray(a * (1 - t) + b * t)


# -- materials ------------------------------------------------------------------------------------
# Each returns linear albedo (H, W, 3), metallic (H, W), roughness (H, W) and height (H, W) in
# texels for the normal map, with the normal strength.

Maps = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]


def wood(rng: np.random.Generator) -> Maps:
    """Varnished oak floor planks: 8 planks across the tile, two staggered joints per plank row."""
    u, v = uv_grid()
    columns = 8
    column = np.floor(u * columns).astype(int)
    x_in = u * columns - column  # 0..1 across the plank
    offsets = rng.random(columns)
    joint_pos = (v + offsets[column]) * 2.0  # two planks per column per tile
    plank = column * 2 + np.floor(joint_pos).astype(int) % 2
    y_in = joint_pos - np.floor(joint_pos)
    tone = 0.8 + 0.35 * rng.random(columns * 2)
    phase = rng.random(columns * 2) * 10
    warp = fbm(rng, 16, 2, octaves=4)  # varies across planks, slowly along them
    # Flat-sawn grain: growth rings cut at a slant appear as long arches along the plank: the ring
    # index grows with the distance from a centre line that wanders slowly along the plank.
    centre = 0.5 + 0.35 * np.sin(2 * np.pi * (2 * v + phase[plank] * 0.1))
    rings = np.abs(x_in - centre) * 3.0 + (warp - 0.5) * 0.8 + 0.6 * (y_in - 0.5) ** 2
    ring = np.abs(np.sin(np.pi * (rings * 6.0 + phase[plank])))
    late = smoothstep(0.55, 0.95, ring)  # the dark latewood lines
    pores = smoothstep(0.62, 0.8, value_noise(rng, 256, 16))  # fine streaks along the grain
    light, dark = np.array([0.42, 0.22, 0.09]), np.array([0.17, 0.075, 0.025])  # linear oak tones
    albedo = mix(light, dark, np.clip(0.7 * late + 0.35 * pores, 0, 1)) * tone[plank][..., None]
    albedo *= (0.92 + 0.16 * fbm(rng, 4, 32, octaves=3))[..., None]
    pixel = 1.0 / SIZE
    gap = np.maximum(smoothstep(1.5 * pixel, 0.0, np.minimum(x_in, 1 - x_in) / columns),
                     smoothstep(1.5 * pixel, 0.0, np.minimum(y_in, 1 - y_in) / 2))
    albedo = mix(albedo, np.array([0.03, 0.018, 0.01]), gap)
    roughness = 0.2 + 0.06 * fbm(rng, 6, octaves=3) + 0.12 * pores + 0.5 * gap
    height = -2.0 * gap + 0.25 * late + 0.15 * pores
    return albedo, np.zeros_like(u), roughness, height, 1.2


def aluminium(rng: np.random.Generator) -> Maps:
    """Brushed aluminium: fine streaks along u."""
    streaks = value_noise(rng, 4, 512) * 0.6 + value_noise(rng, 8, 256) * 0.4
    blotch = fbm(rng, 3, octaves=4)
    f0 = np.array([0.913, 0.922, 0.924])  # aluminium's F0 (linear), real-time rendering references
    albedo = f0 * (0.94 + 0.05 * streaks + 0.02 * blotch)[..., None]
    roughness = 0.26 + 0.12 * streaks + 0.06 * blotch
    return albedo, np.ones_like(streaks), roughness, streaks * 1.5, 0.6


def rusted_iron(rng: np.random.Generator) -> Maps:
    """Iron with patches of flaking rust, pitted where the rust is."""
    patches = fbm(rng, 4, octaves=6)
    detail = fbm(rng, 24, octaves=4)
    rust = smoothstep(0.47, 0.58, patches + 0.18 * (detail - 0.5))
    iron_f0 = np.array([0.56, 0.57, 0.58])  # iron's F0 (linear)
    grime = 0.55 + 0.35 * fbm(rng, 8, octaves=4)
    scratches = smoothstep(0.75, 0.95, value_noise(rng, 2, 128)) * 0.12
    iron = iron_f0 * (grime + scratches)[..., None]
    orange, brown = np.array([0.36, 0.12, 0.035]), np.array([0.10, 0.04, 0.015])
    rust_color = mix(orange, brown, smoothstep(0.3, 0.75, detail))
    albedo = mix(iron, rust_color, rust)
    metallic = 1.0 - rust
    roughness = mix(0.32 + 0.2 * (1 - grime), 0.88 + 0.08 * (detail - 0.5), rust)
    pits = smoothstep(0.12, 0.0, worley(rng, 40)) * rust
    height = rust * 2.0 + rust * detail * 3.0 - pits * 2.0
    return albedo, metallic, roughness, height, 1.5


def gold(rng: np.random.Generator) -> Maps:
    """Polished gold with a faint hammered surface and a few smudges."""
    dents = worley(rng, 10)
    f0 = np.array([1.0, 0.766, 0.336])  # gold's F0 (linear)
    smudge = smoothstep(0.55, 0.75, fbm(rng, 3, octaves=5))
    albedo = f0 * (0.97 + 0.03 * fbm(rng, 16, octaves=3))[..., None]
    roughness = 0.12 + 0.16 * smudge + 0.04 * fbm(rng, 32, octaves=2)
    height = -(dents ** 2) * 6.0
    return albedo, np.ones_like(dents), roughness, height, 0.5


def brick(rng: np.random.Generator) -> Maps:
    """Red brick wall, running bond: 8 bricks across, 20 courses per tile, recessed mortar."""
    u, v = uv_grid()
    rows, across = 20, 8
    row = np.floor(v * rows).astype(int)
    x = u * across + 0.5 * (row % 2)
    col = np.floor(x).astype(int) % across
    fx, fy = x - np.floor(x), v * rows - row
    brick_id = row * across + col
    mortar_u, mortar_v = 0.05, 0.12  # joint widths as fractions of a brick
    edge = np.minimum(np.minimum(fx, 1 - fx) / mortar_u, np.minimum(fy, 1 - fy) / mortar_v)
    face = smoothstep(0.5, 1.3, edge)  # 0 in the mortar, 1 on the brick face, bevelled between
    tone = rng.random(rows * across)
    burnt = rng.random(rows * across) < 0.12
    base = mix(np.array([0.30, 0.075, 0.04]), np.array([0.42, 0.15, 0.07]), tone[brick_id])
    base = np.where(burnt[brick_id][..., None], base * 0.55, base)
    specks = smoothstep(0.7, 0.85, value_noise(rng, 128, 128))
    surface = fbm(rng, 32, octaves=4)
    brick_color = base * (0.8 + 0.35 * surface)[..., None] * (1 - 0.35 * specks)[..., None]
    mortar = np.array([0.42, 0.40, 0.36]) * (0.85 + 0.3 * fbm(rng, 64, octaves=2))[..., None]
    albedo = mix(mortar, brick_color, face)
    roughness = mix(0.96, 0.82 + 0.1 * surface, face)
    height = face * 3.0 + surface * face * 1.2 - specks * 0.3
    return albedo, np.zeros_like(u), roughness, height, 1.0


def tread_plate(rng: np.random.Generator) -> Maps:
    """Aluminium tread (diamond) plate: 16 x 16 cells per tile, raised lozenges at +-45 degrees."""
    u, v = uv_grid()
    cells = 16
    cx, cy = u * cells, v * cells
    ix, iy = np.floor(cx).astype(int), np.floor(cy).astype(int)
    px, py = cx - ix - 0.5, cy - iy - 0.5
    sign = np.where((ix + iy) % 2 == 0, 1.0, -1.0)
    a = (px + sign * py) / math.sqrt(2)  # along the lozenge
    b = (px - sign * py) / math.sqrt(2)  # across it
    d = np.sqrt((a / 0.36) ** 2 + (b / 0.085) ** 2)
    raised = smoothstep(1.0, 0.7, d)
    grime = fbm(rng, 2, octaves=6)  # large, faint patches: the plate is worn, not camouflaged
    scuffs = smoothstep(0.6, 0.8, value_noise(rng, 64, 2)) * 0.5
    f0 = np.array([0.913, 0.922, 0.924])
    dirt = (1 - raised) * smoothstep(0.4, 0.75, grime)
    albedo = f0 * (0.84 + 0.08 * raised - 0.08 * dirt + 0.03 * scuffs)[..., None]
    roughness = 0.32 + 0.12 * (1 - raised) + 0.12 * dirt - 0.06 * raised * scuffs
    height = raised * 4.0 + grime * 0.2
    return albedo, np.ones_like(u), roughness, height, 1.0


MATERIALS: dict[str, Callable[[np.random.Generator], Maps]] = {
    "wood": wood,
    "aluminium": aluminium,
    "rusted_iron": rusted_iron,
    "gold": gold,
    "brick": brick,
    "tread_plate": tread_plate,
}


def write_png(path: Path, pixels: np.ndarray) -> None:
    """8-bit PNG through OpenImageIO, best zlib compression (deterministic bytes)."""
    data = np.clip(np.round(pixels * 255.0), 0, 255).astype(np.uint8)
    if data.ndim == 2:
        data = data[..., None]  # OpenImageIO reads a 2-D array as one row per array row of W * C values
    data = np.ascontiguousarray(data)
    spec = oiio.ImageSpec(data.shape[1], data.shape[0], data.shape[2], "uint8")
    spec.attribute("png:compressionLevel", 9)
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec) or not out.write_image(data):
        raise OSError(f"{path}: {oiio.geterror()}")
    out.close()


def write_textures(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for index, (name, make) in enumerate(MATERIALS.items()):
        rng = np.random.default_rng(1000 + index)
        albedo, metallic, roughness, height, strength = make(rng)
        write_png(folder / f"{name}_albedo.png", srgb(albedo))
        write_png(folder / f"{name}_metallic.png", np.clip(metallic, 0, 1))
        write_png(folder / f"{name}_roughness.png", np.clip(roughness, 0, 1))
        write_png(folder / f"{name}_normal.png", normal_map(height, strength) * 0.5 + 0.5)


# -- the sky ---------------------------------------------------------------------------------------


def sun_direction() -> np.ndarray:
    """Unit vector toward the sun (engine space: Y up, the camera looks down -Z)."""
    e, a = math.radians(SUN_ELEVATION), math.radians(SUN_AZIMUTH)
    return np.array([math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)])


def latlong_directions(width: int, height: int) -> np.ndarray:
    """(H, W, 3) unit directions of lat-long pixel centres, OpenEXR's convention: row 0 at latitude
    +pi/2 (+Y), column 0 at longitude +pi, longitude 0 along +Z and +pi/2 along +X."""
    y, x = np.mgrid[0:height, 0:width] + 0.5
    lat = math.pi / 2 - math.pi * y / height
    lon = math.pi - 2 * math.pi * x / width
    return np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)], axis=-1)


def preetham(directions: np.ndarray, sun: np.ndarray, turbidity: float) -> np.ndarray:
    """(..., 3) linear Rec.709 sky radiance (relative) of the Preetham model above the horizon."""
    t = turbidity
    theta_s = math.acos(float(np.clip(sun[1], -1, 1)))
    cos_theta = np.clip(directions[..., 1], 1e-3, 1.0)
    gamma = np.arccos(np.clip(directions @ sun, -1.0, 1.0))

    def perez(a: float, b: float, c: float, d: float, e: float, cos_t: np.ndarray, g: np.ndarray) -> np.ndarray:
        return np.asarray((1 + a * np.exp(b / cos_t)) * (1 + c * np.exp(d * g) + e * np.cos(g) ** 2))

    coefficients = {  # Perez coefficients per turbidity, Preetham et al. 1999, appendix A.2
        "Y": (0.1787 * t - 1.4630, -0.3554 * t + 0.4275, -0.0227 * t + 5.3251, 0.1206 * t - 2.5771,
              -0.0670 * t + 0.3703),
        "x": (-0.0193 * t - 0.2592, -0.0665 * t + 0.0008, -0.0004 * t + 0.2125, -0.0641 * t - 0.8989,
              -0.0033 * t + 0.0452),
        "y": (-0.0167 * t - 0.2608, -0.0950 * t + 0.0092, -0.0079 * t + 0.2102, -0.0441 * t - 1.6537,
              -0.0109 * t + 0.0529),
    }
    chi = (4.0 / 9.0 - t / 120.0) * (math.pi - 2 * theta_s)
    zenith_y = (4.0453 * t - 4.9710) * math.tan(chi) - 0.2155 * t + 2.4192
    ts = np.array([theta_s**3, theta_s**2, theta_s, 1.0])
    tt = np.array([t * t, t, 1.0])
    mx = np.array([[0.00166, -0.00375, 0.00209, 0], [-0.02903, 0.06377, -0.03202, 0.00394],
                   [0.11693, -0.21196, 0.06052, 0.25886]])
    my = np.array([[0.00275, -0.00610, 0.00317, 0], [-0.04214, 0.08970, -0.04153, 0.00516],
                   [0.15346, -0.26756, 0.06670, 0.26688]])
    zenith = {"Y": zenith_y, "x": float(tt @ mx @ ts), "y": float(tt @ my @ ts)}
    one = np.ones(1)
    values = {}
    for k, (a, b, c, d, e) in coefficients.items():
        values[k] = zenith[k] * perez(a, b, c, d, e, cos_theta, gamma) / perez(a, b, c, d, e, one, np.array([theta_s]))
    big_y, x, y = values["Y"], values["x"], values["y"]
    big_x = x / y * big_y
    big_z = (1 - x - y) / y * big_y
    xyz = np.stack([big_x, big_y, big_z], axis=-1)
    to_rgb = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
    return np.maximum(xyz @ to_rgb.T, 0.0)


def sky_image() -> np.ndarray:
    """(H, W, 3) float32 lat-long sky radiance, scaled as the module docstring says."""
    width, height = SKY_SIZE
    dirs = latlong_directions(width, height)
    sun = sun_direction()
    above = dirs[..., 1] > 0.0
    sky = preetham(dirs, sun, TURBIDITY) * above[..., None]
    # Irradiance of the upper hemisphere on a horizontal surface, by the pixels' solid angles.
    lat = math.pi / 2 - math.pi * (np.arange(height) + 0.5) / height
    solid = (np.cos(lat) * (math.pi / height) * (2 * math.pi / width))[:, None]
    irradiance = float((sky[..., 1] * np.clip(dirs[..., 1], 0, None) * solid).sum())
    sky *= SKY_TO_SUN * SUN_ILLUMINANCE / irradiance
    # Ground: a grey-green field lit by sun and sky (Lambert, albedo 0.18), fading into haze.
    ground_radiance = 0.18 * (SUN_ILLUMINANCE * sun[1] + SKY_TO_SUN * SUN_ILLUMINANCE) / math.pi
    ground = np.array([0.85, 0.9, 0.75]) * ground_radiance
    horizon = sky[height // 2 - 1].mean(axis=0)
    fade = smoothstep(0.0, 0.08, -dirs[..., 1])[..., None]
    below = ~above[..., None]
    sky = np.where(below, horizon * (1 - fade) + ground * fade, sky)
    # Sun disc (0.53 degrees): bright enough to glint in metals, little energy next to the DistantLight.
    disc = np.degrees(np.arccos(np.clip(dirs @ sun, -1, 1))) < 0.53 / 2 + 180.0 / height * 0.5
    sky[disc] = np.array([1.0, 0.95, 0.85]) * 400.0
    return np.ascontiguousarray(sky, dtype=np.float32)


def write_sky(path: Path) -> None:
    pixels = sky_image()
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, "half")
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", "")  # else OpenImageIO stamps the time of writing: no reproducible bytes
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec) or not out.write_image(pixels):
        raise OSError(f"{path}: {oiio.geterror()}")
    out.close()


# -- the shader ball mesh ----------------------------------------------------------------------------


class MeshBuilder:
    """Quads accumulated with per-vertex points, normals and uvs, and a subset name per face."""

    def __init__(self) -> None:
        self.points: list[np.ndarray] = []
        self.normals: list[np.ndarray] = []
        self.uvs: list[np.ndarray] = []
        self.faces: list[np.ndarray] = []
        self.subsets: list[str] = []
        self.count = 0

    def surface(self, p: np.ndarray, n: np.ndarray, uv: np.ndarray, subset: str, flip: bool = False) -> None:
        """A grid of (rings, columns) vertices: p, n (rings, cols, 3), uv (rings, cols, 2); quads
        counter-clockwise seen from the side `n` points to, given rings running against +v of the
        surface and columns along +u (flip reverses the winding)."""
        rings, cols = p.shape[:2]
        index = self.count + np.arange(rings * cols).reshape(rings, cols)
        a, b = index[:-1, :-1], index[:-1, 1:]
        c, d = index[1:, :-1], index[1:, 1:]
        quads = np.stack([a, c, d, b], axis=-1).reshape(-1, 4)
        if flip:
            quads = quads[:, ::-1]
        self.points.append(p.reshape(-1, 3))
        self.normals.append(n.reshape(-1, 3))
        self.uvs.append(uv.reshape(-1, 2))
        self.faces.append(quads)
        self.subsets += [subset] * len(quads)
        self.count += rings * cols


def revolve(builder: MeshBuilder, r: np.ndarray, h: np.ndarray, nr: np.ndarray, nh: np.ndarray, v: np.ndarray,
            subset: str, center: np.ndarray, frame: np.ndarray, segments: int, u_repeat: float = 2.0,
            flip: bool = False) -> None:
    """Revolve the profile (r, h) (listed from +axis toward -axis) with its normals (nr, nh) around
    frame[2] through `center`; frame (3, 3) rows: x, y, axis (right-handed)."""
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    # Around the axis, counter-clockwise seen from +axis: angle from frame x toward frame y.
    ring = np.cos(phi)[None, :, None] * frame[0] + np.sin(phi)[None, :, None] * frame[1]
    p = center + r[:, None, None] * ring + h[:, None, None] * frame[2]
    n = nr[:, None, None] * ring + nh[:, None, None] * frame[2]
    uv = np.stack(np.broadcast_arrays(phi[None, :] / (2 * math.pi) * u_repeat, v[:, None]), axis=-1)
    builder.surface(p, n, uv, subset, flip)


def shader_ball() -> MeshBuilder:
    """The shader ball, standing on y = 0, about 1.05 m tall (see the module docstring)."""
    b = MeshBuilder()
    up = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # x = +Z, y = +X, axis = +Y
    radius, inner, core, cut = 0.45, 0.42, 0.38, 0.085
    center = np.array([0.0, 0.6, 0.0])
    tilt = math.radians(30.0)  # the band's axis leans toward the camera (+Z)
    axis = np.array([0.0, math.cos(tilt), math.sin(tilt)])
    side = np.array([1.0, 0.0, 0.0])
    frame = np.stack([np.cross(side, axis), side, axis])  # right-handed: x cross y = axis
    frame[0] /= np.linalg.norm(frame[0])
    rings = 40

    def sphere_part(rad: float, t0: float, t1: float, v_of: Callable[[np.ndarray], np.ndarray], subset: str,
                    inward: bool, f: np.ndarray, segs: int) -> None:
        theta = np.linspace(t0, t1, max(int(rings * (t1 - t0) / math.pi) + 2, 3))
        nr, nh = np.sin(theta), np.cos(theta)
        sign = -1.0 if inward else 1.0
        revolve(b, rad * nr, rad * nh, sign * nr, sign * nh, v_of(theta), subset, center, f, segs, flip=inward)

    def v_sphere(theta: np.ndarray) -> np.ndarray:
        return np.asarray(1.0 - theta / math.pi)

    t_out, t_in = math.acos(cut / radius), math.acos(cut / inner)
    # Outer shell, above and below the band (cut at axial heights +-cut).
    sphere_part(radius, 0.0, t_out, v_sphere, "Shell", False, frame, 96)
    sphere_part(radius, math.pi - t_out, math.pi, v_sphere, "Shell", False, frame, 96)
    # Inner surface of the shell (faces the core).
    sphere_part(inner, 0.0, t_in, v_sphere, "Shell", True, frame, 96)
    sphere_part(inner, math.pi - t_in, math.pi, v_sphere, "Shell", True, frame, 96)
    # The cut faces (lips): flat annuli at +-cut, the upper one facing -axis, the lower +axis.
    r_out, r_in = math.sqrt(radius**2 - cut**2), math.sqrt(inner**2 - cut**2)
    lip_r = np.array([r_in, r_out])
    for h, facing in ((cut, -1.0), (-cut, 1.0)):
        v0 = 1.0 - math.acos(h / radius) / math.pi
        revolve(b, lip_r if facing > 0 else lip_r[::-1], np.full(2, h), np.zeros(2), np.full(2, facing),
                np.array([v0 + 0.01, v0 - 0.01]), "Shell", center, frame, 96, flip=False)
    # Core sphere, around the vertical axis.
    sphere_part(core, 0.0, math.pi, v_sphere, "Core", False, up, 64)

    # Pedestal: a disc with a rounded rim and a neck up into the core.
    profile = [  # (r, y, nr, ny) from the top of the neck down to the bottom rim
        (0.12, 0.26, 1.0, 0.0), (0.12, 0.2, 1.0, 0.0), (0.19, 0.075, 0.87, 0.5),
    ]
    neck = np.array(profile)
    revolve(b, neck[:, 0], neck[:, 1], neck[:, 2], neck[:, 3], neck[:, 1] * 2.0, "Base", np.zeros(3), up, 64)
    top = np.array([(0.19, 0.07, 0.0, 1.0), (0.33, 0.07, 0.0, 1.0)])
    revolve(b, top[:, 0], top[:, 1], top[:, 2], top[:, 3], np.array([0.2, 0.1]), "Base", np.zeros(3), up, 64)
    fillet = np.linspace(math.pi / 2, 0.0, 7)  # quarter round of radius 0.02 at the rim
    rim_r, rim_y = 0.33 + 0.02 * np.cos(fillet), 0.05 + 0.02 * np.sin(fillet)
    revolve(b, rim_r, rim_y, np.cos(fillet), np.sin(fillet), 0.1 - np.linspace(0, 0.03, 7), "Base",
            np.zeros(3), up, 64)
    wall = np.array([(0.35, 0.05, 1.0, 0.0), (0.35, 0.0, 1.0, 0.0)])
    revolve(b, wall[:, 0], wall[:, 1], wall[:, 2], wall[:, 3], np.array([0.07, 0.0]), "Base", np.zeros(3), up, 64)
    return b


def write_ball(path: Path) -> None:
    """shaderball.usdc: the mesh at /ShaderBall/Geom with its three GeomSubsets."""
    b = shader_ball()
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/ShaderBall")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/ShaderBall/Geom")
    points = np.concatenate(b.points).astype(np.float32)
    faces = np.concatenate(b.faces)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 4, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.reshape(-1).astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    lower, upper = points.min(axis=0), points.max(axis=0)
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lower)), Gf.Vec3f(*map(float, upper))]))
    normals = np.concatenate(b.normals)
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)).astype(np.float32)
    primvars = UsdGeom.PrimvarsAPI(mesh)
    primvars.CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec3fArray.FromNumpy(normals)
    )
    primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec2fArray.FromNumpy(np.concatenate(b.uvs).astype(np.float32))
    )
    names = np.array(b.subsets)
    binding = UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim())
    neutral = neutral_material(stage, "/ShaderBall/Looks/Neutral")
    for name in ("Shell", "Core", "Base"):
        faces = Vt.IntArray.FromNumpy(np.flatnonzero(names == name).astype(np.int32))
        subset = binding.CreateMaterialBindSubset(name, faces)
        if name != "Shell":  # the shell takes the ball's material, bound on the instance
            UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(neutral)
    binding.SetMaterialBindSubsetsFamilyType(UsdGeom.Tokens.partition)
    stage.GetRootLayer().Save()


def neutral_material(stage: Usd.Stage, path: str) -> UsdShade.Material:
    """A mid-grey rough dielectric for the ball's core and pedestal."""
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.18, 0.18, 0.18))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.55)
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


# -- the scene -------------------------------------------------------------------------------------------


def textured_material(stage: Usd.Stage, path: str, name: str, uv_scale: float | None = None) -> UsdShade.Material:
    """A UsdPreviewSurface reading the four maps of material `name` through one st reader."""
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    shader.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    st_name = material.CreateInput("frame:stPrimvarName", Sdf.ValueTypeNames.Token)
    st_name.Set("st")
    reader = UsdShade.Shader.Define(stage, f"{path}/stReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).ConnectToSource(st_name)
    st_source = reader.ConnectableAPI()
    st_output = "result"
    if uv_scale is not None:
        transform = UsdShade.Shader.Define(stage, f"{path}/stTransform")
        transform.CreateIdAttr("UsdTransform2d")
        transform.CreateInput("in", Sdf.ValueTypeNames.Float2).ConnectToSource(st_source, "result")
        transform.CreateInput("scale", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(uv_scale, uv_scale))
        transform.CreateOutput("result", Sdf.ValueTypeNames.Float2)
        st_source, st_output = transform.ConnectableAPI(), "result"
    reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    maps = {
        "diffuseColor": ("albedo", "rgb", Sdf.ValueTypeNames.Float3, "sRGB"),
        "metallic": ("metallic", "r", Sdf.ValueTypeNames.Float, "raw"),
        "roughness": ("roughness", "r", Sdf.ValueTypeNames.Float, "raw"),
        "normal": ("normal", "rgb", Sdf.ValueTypeNames.Float3, "raw"),
    }
    for input_name, (suffix, output, value_type, color_space) in maps.items():
        texture = UsdShade.Shader.Define(stage, f"{path}/{suffix.capitalize()}")
        texture.CreateIdAttr("UsdUVTexture")
        texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(f"./shaderballs/textures/{name}_{suffix}.png")
        texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st_source, st_output)
        texture.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
        texture.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
        texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(color_space)
        if input_name == "normal":
            texture.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2.0, 2.0, 2.0, 1.0))
            texture.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-1.0, -1.0, -1.0, 0.0))
        texture.CreateOutput(output, value_type)
        shader.CreateInput(input_name, value_type).ConnectToSource(texture.ConnectableAPI(), output)
    return material


def look_rotation(forward: np.ndarray) -> Gf.Quatf:
    """Rotation whose local -Z points along `forward` and local +Y leans toward +Y (USD cameras
    and lights look down -Z)."""
    up = np.array([0.0, 1.0, 0.0])
    z = -forward / np.linalg.norm(forward)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = Gf.Matrix3d(*x, *y, *z)  # rows are the images of the axes (USD's row-vector convention)
    return Gf.Quatf(m.ExtractRotation().GetQuat())


def write_scene(out: Path) -> None:
    """shaderballs.usda, referencing shaderballs/shaderball.usdc and the textures."""
    path = out / "shaderballs.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.GetRootLayer().documentation = "Speculum's demo: five shader balls (written by tools/make_shaderballs.py)"
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())

    ball_class = stage.CreateClassPrim("/_ShaderBall")
    ball_class.GetReferences().AddReference("./shaderballs/shaderball.usdc")

    looks = "/World/Looks"
    UsdGeom.Scope.Define(stage, looks)
    for ball, (prim_name, material_name) in enumerate(BALLS):
        material = textured_material(stage, f"{looks}/{prim_name}", material_name)
        xform = UsdGeom.Xform.Define(stage, f"/World/Balls/{prim_name}")
        prim = xform.GetPrim()
        prim.GetReferences().AddInternalReference("/_ShaderBall")
        prim.SetInstanceable(True)
        xform.AddTranslateOp().Set(Gf.Vec3d((ball - 2) * SPACING, 0.0, 0.0))
        xform.AddRotateYOp().Set(-20.0 + 10.0 * ball)  # each shows its cut a little differently
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)

    floor_material = textured_material(stage, f"{looks}/Floor", "tread_plate", uv_scale=2.0)
    floor = UsdGeom.Mesh.Define(stage, "/World/Floor")
    half = 20.0
    floor.CreatePointsAttr([(-half, 0, -half), (-half, 0, half), (half, 0, half), (half, 0, -half)])
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    floor.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    floor.CreateExtentAttr([(-half, 0, -half), (half, 0, half)])
    UsdGeom.PrimvarsAPI(floor).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.constant).Set(
        [(0, 1, 0)]
    )
    UsdGeom.PrimvarsAPI(floor).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
        [(-half, half), (-half, -half), (half, -half), (half, half)]  # metres: u along +X, v along -Z
    )
    UsdShade.MaterialBindingAPI.Apply(floor.GetPrim()).Bind(floor_material)

    camera = UsdGeom.Camera.Define(stage, "/World/Camera")
    camera.CreateFocalLengthAttr(30.0)
    camera.CreateHorizontalApertureAttr(36.0)
    camera.CreateVerticalApertureAttr(20.25)
    camera.CreateClippingRangeAttr(Gf.Vec2f(0.05, 200.0))
    eye, target = np.array([0.0, 1.45, 5.6]), np.array([0.0, 0.5, 0.0])
    camera_xform = UsdGeom.Xformable(camera)
    camera_xform.AddTranslateOp().Set(Gf.Vec3d(*eye))
    camera_xform.AddOrientOp().Set(look_rotation(target - eye))

    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateIntensityAttr(SUN_ILLUMINANCE)
    sun.CreateAngleAttr(0.53)
    sun.CreateColorAttr(Gf.Vec3f(1.0, 0.96, 0.9))
    UsdGeom.Xformable(sun).AddOrientOp().Set(look_rotation(-sun_direction()))

    sky = UsdLux.DomeLight.Define(stage, "/World/Sky")
    sky.CreateIntensityAttr(1.0)
    sky.CreateTextureFileAttr("./shaderballs/sky.exr")
    sky.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
    stage.GetRootLayer().Save()


def main(argv: list[str]) -> int:
    out = Path(argv[1]) if len(argv) > 1 else DEFAULT_OUT
    assets = out / "shaderballs"
    assets.mkdir(parents=True, exist_ok=True)
    write_textures(assets / "textures")
    write_sky(assets / "sky.exr")
    write_ball(assets / "shaderball.usdc")
    write_scene(out)
    total = sum(f.stat().st_size for f in assets.rglob("*") if f.is_file())
    print(f"wrote {out / 'shaderballs.usda'} and {assets}/ ({total / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
