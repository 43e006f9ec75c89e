"""What a pass is: a class that declares its settings, what it reads and writes, and its debug views.

A pass (one module of engine/render/, one shader folder; docs/architecture.md, "Adding a pass")
derives from :class:`Pass` and declares, as class attributes:

``name``
    its name in the pass list, the timings and the messages;
``settings``
    the settings type it reads (engine/settings.py), or None. When that type is an
    :class:`~engine.settings.Effect` and the frame has it off (absent, or not enabled), the renderer
    does not run the pass but calls :meth:`Pass.skip`, and nothing it writes is available this
    frame -- unless ``always`` is set (the pass runs, and reads its settings' defaults itself);
``reads``
    names it reads: render targets, or resources other passes publish. A plain name must have an
    earlier writer; an :class:`Input` can be ``optional`` (its ``define`` is 1 when a pass produced
    it this frame, 0 otherwise: :meth:`Pass.input_defines`) or read from the ``previous`` frame;
``writes``
    a :class:`Target` allocates a render target at the output size and writes it (one pass per
    target); a plain name writes a target another pass allocated (the sky draws into the lit
    frame) or publishes a resource by value (:meth:`Pass.publish`: shadow maps, IBL maps);
``views``
    the debug views it owns (:class:`View`): the renderer lists them (``lighting.view``'s
    choices) and, when one is shown, calls the owner's :meth:`Pass.show` with the lit HDR target
    after the history pass kept the lit frame.

The renderer checks the declarations once, when it is built (:func:`check_order`). Each frame it
runs the passes in order; a pass's targets are available to the passes after it once it ran, and its
resources once it published them. Compute work goes through :meth:`RenderContext.dispatch`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import moderngl

from engine.render.shaders import LOCAL_SIZE, DefineValue, ShaderLibrary
from engine.render.targets import Targets
from engine.render.uniforms import set_uniform
from engine.settings import Effect

if TYPE_CHECKING:
    from engine.render.frame import FrameData
    from engine.render.meshes import InstanceCache, MeshCache
    from engine.render.textures import TextureCache


class PipelineError(ValueError):
    """A pass list whose declarations do not fit together; the message names the passes."""


@dataclass(frozen=True, slots=True)
class Target:
    """A render target a pass allocates (at the output size) and writes: `components` channels of
    moderngl dtype `dtype` ("f1", "f2", "f4"), or a 32-bit float depth texture when `depth`."""

    name: str
    components: int = 4
    dtype: str = "f1"
    depth: bool = False


@dataclass(frozen=True, slots=True)
class Input:
    """A read. optional: may be missing (then `define`, if given, is 0 in the reader's programs).
    previous: what a pass wrote in the previous frame (a writer anywhere in the list will do)."""

    name: str
    optional: bool = False
    define: str | None = None
    previous: bool = False


@dataclass(frozen=True, slots=True)
class View:
    """A debug view (a ``lighting.view`` value) and how the frame treats it.

    raw: shown as stored (no exposure, curve or sRGB encoding). sky: the sky pass draws the
    background. history: the lit frame is kept as next frame's SSR history (the views that show
    the whole lit frame, or draw over it after it was kept). aliases: other names for it. doc: one
    line for the docs.
    """

    name: str
    raw: bool = False
    sky: bool = False
    history: bool = False
    aliases: tuple[str, ...] = ()
    doc: str = ""


def _name(entry: str | Target | Input) -> str:
    return entry if isinstance(entry, str) else entry.name


@dataclass(slots=True)
class Published:
    """What a pass made available this frame: a value (None for a target), and defines for readers."""

    value: Any = None
    defines: dict[str, DefineValue] = field(default_factory=dict)


class RenderContext:
    """What passes share: the GL context, shaders, targets, the mesh/instance/texture caches, what
    was published this frame and last frame, and the debug views of the pipeline."""

    def __init__(
        self,
        ctx: moderngl.Context,
        shaders: ShaderLibrary,
        targets: Targets,
        meshes: MeshCache,
        instances: InstanceCache,
        textures: TextureCache,
    ) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.targets = targets
        self.meshes = meshes
        self.instances = instances
        self.textures = textures
        #: Every view of the pipeline (aliases included) -> (its View, the owning pass's name).
        self.views: dict[str, tuple[View, str]] = {}
        #: The view this frame shows (set by the renderer before the passes run).
        self.view: View = View("all")
        self.published: dict[str, Published] = {}
        self.previous: dict[str, Published] = {}

    def begin_frame(self, view: View) -> None:
        """Forget what was published two frames ago; this frame shows `view`."""
        self.previous, self.published = self.published, {}
        self.view = view

    def dispatch(
        self,
        shader: moderngl.ComputeShader,
        size: Sequence[int],
        textures: Iterable[tuple[str, Any]] = (),
        images: Iterable[tuple[Any, bool, bool, int]] = (),
        uniforms: Mapping[str, Any] | None = None,
        layers: int = 1,
    ) -> None:
        """Run `shader` over `size` (width, height) invocations, in work groups of LOCAL_SIZE²
        (``layers`` groups deep: the faces of a cube map), then wait for its writes.

        textures: (sampler uniform, texture) bound to texture units 0, 1, ... in order. images:
        (texture, read, write, mip level) bound to image units 0, 1, ... uniforms: name -> value
        (engine/render/uniforms.py's conventions).
        """
        for unit, (uniform, texture) in enumerate(textures):
            texture.use(unit)
            set_uniform(shader, uniform, unit)
        for unit, (texture, read, write, level) in enumerate(images):
            texture.bind_to_image(unit, read=read, write=write, level=level)
        for name, value in (uniforms or {}).items():
            set_uniform(shader, name, value)
        shader.run(math.ceil(size[0] / LOCAL_SIZE), math.ceil(size[1] / LOCAL_SIZE), layers)
        self.ctx.memory_barrier()


class Pass:
    """Base of a pass (see the module docstring). Subclasses set the class attributes and
    implement :meth:`run`; the constructor takes the shared :class:`RenderContext` only."""

    name: ClassVar[str] = ""
    settings: ClassVar[type | None] = None
    always: ClassVar[bool] = False
    reads: ClassVar[tuple[str | Input, ...]] = ()
    writes: ClassVar[tuple[str | Target, ...]] = ()
    views: ClassVar[tuple[View, ...]] = ()
    #: Folders searched for this pass's shaders after the engine's (a pass outside the engine).
    shader_dirs: ClassVar[tuple[Path, ...]] = ()
    #: Bytes per output pixel of the textures the pass makes itself (beyond its Targets), at most:
    #: the renderer's memory estimate (Renderer.memory_needed) adds them.
    own_bytes_per_pixel: ClassVar[float] = 0.0

    def __init__(self, gpu: RenderContext) -> None:
        self.gpu = gpu
        self.ctx = gpu.ctx
        self.shaders = gpu.shaders
        self.targets = gpu.targets

    def run(self, frame: FrameData) -> None:
        """Draw this frame's part of the pipeline."""
        raise NotImplementedError

    def skip(self, frame: FrameData) -> None:
        """Called instead of :meth:`run` when the frame has this pass's effect off."""

    def frames_wanted(self, frame: FrameData) -> int:
        """Frames this pass wants drawn after `frame` (a frame it ran in) when something changed in
        it and nothing changes in them, for what it accumulates over frames to converge (TAA: a
        whole jitter cycle); 0 for a pass that keeps nothing. The player, drawing on demand,
        draws the most that a pass wants before it waits (Renderer.frames_wanted)."""
        return 0

    def show(self, frame: FrameData, view: str, out: moderngl.Texture) -> None:
        """Write debug view `view` (one of :attr:`views`, canonical name) into `out`, the lit HDR
        target (RGBA16F, full size), whether or not this pass ran this frame; the passes that draw
        their views in :meth:`run` leave this empty."""

    def release(self) -> None:
        """Release what the pass made (targets belong to the renderer)."""

    # -- what the pass produces and reads ---------------------------------------------------------

    def publish(self, name: str, value: Any = None, **defines: DefineValue) -> None:
        """Make `name` (a declared write) available to the passes after this one, this frame (and
        to readers of the previous frame, next frame), with `defines` for their programs."""
        if name not in {_name(w) for w in self.writes}:
            raise PipelineError(f"pass {self.name!r} publishes {name!r}, which it does not declare in writes")
        self.gpu.published[name] = Published(value, dict(defines))

    def input(self, name: str) -> Any:
        """The value published under declared read `name` (this frame's, or last frame's for a
        ``previous`` read), or None when nothing produced it."""
        entry = _read(type(self), name)
        found = (self.gpu.previous if entry.previous else self.gpu.published).get(name)
        return found.value if found is not None else None

    def has(self, name: str) -> bool:
        """Whether declared read `name` was produced (this frame, or last frame for ``previous``)."""
        entry = _read(type(self), name)
        return name in (self.gpu.previous if entry.previous else self.gpu.published)

    def input_defines(self) -> dict[str, DefineValue]:
        """The defines of the optional reads (1 when produced, else 0) and those their producers
        published with them."""
        out: dict[str, DefineValue] = {}
        for read in self.reads:
            if isinstance(read, str):
                continue
            board = self.gpu.previous if read.previous else self.gpu.published
            found = board.get(read.name)
            if read.define is not None:
                out[read.define] = found is not None
            if found is not None:
                out.update(found.defines)
        return out

    def settings_of(self, frame: FrameData) -> Any:
        """This pass's settings in `frame` (None when off; defaults for an ``always`` pass)."""
        cls = type(self).settings
        assert cls is not None, f"pass {self.name!r} names no settings type"
        found = frame.get(cls)
        return found if found is not None or not type(self).always else cls()


def _read(cls: type[Pass], name: str) -> Input:
    for read in cls.reads:
        if _name(read) == name:
            return read if isinstance(read, Input) else Input(read)
    raise PipelineError(f"pass {cls.name!r} reads {name!r}, which it does not declare in reads")


def is_optional_effect(cls: type[Pass]) -> bool:
    """Whether the renderer skips `cls` when the frame has its settings off."""
    return cls.settings is not None and issubclass(cls.settings, Effect) and not cls.always


def check_order(passes: Sequence[type[Pass]]) -> None:
    """PipelineError unless every read of every pass has an earlier writer (or is optional, or reads
    the previous frame of a writer anywhere), each target is allocated by one pass, names and view
    names are unique."""
    names: dict[str, type[Pass]] = {}
    allocated: dict[str, type[Pass]] = {}
    views: dict[str, type[Pass]] = {}
    for cls in passes:
        if not cls.name:
            raise PipelineError(f"{cls.__name__} has no name")
        if cls.name in names:
            raise PipelineError(f"two passes are named {cls.name!r}: {names[cls.name].__name__} and {cls.__name__}")
        names[cls.name] = cls
        for w in cls.writes:
            if isinstance(w, Target):
                if w.name in allocated:
                    raise PipelineError(
                        f"target {w.name!r} is allocated by pass {allocated[w.name].name!r} and by pass {cls.name!r}"
                    )
                allocated[w.name] = cls
        for v in cls.views:
            for n in (v.name, *v.aliases):
                if n in views:
                    raise PipelineError(f"view {n!r} is declared by pass {views[n].name!r} and by pass {cls.name!r}")
                views[n] = cls
    writers: dict[str, list[int]] = {}
    for i, cls in enumerate(passes):
        for w in cls.writes:
            writers.setdefault(_name(w), []).append(i)
    for i, cls in enumerate(passes):
        for read in cls.reads:
            entry = read if isinstance(read, Input) else Input(read)
            where = writers.get(entry.name, [])
            if entry.previous:
                if not where and not entry.optional:
                    raise PipelineError(f"pass {cls.name!r} reads last frame's {entry.name!r}, which no pass writes")
                continue
            if any(j < i for j in where):
                continue
            later = [passes[j].name for j in where if j > i]
            if later:
                raise PipelineError(
                    f"pass {cls.name!r} reads {entry.name!r}, which pass {later[0]!r} writes after it"
                )
            if not entry.optional:
                raise PipelineError(f"pass {cls.name!r} reads {entry.name!r}, which no pass writes")


#: Bytes per channel of a Target's dtype.
DTYPE_BYTES = {"f1": 1, "f2": 2, "f4": 4}


def bytes_per_pixel(passes: Sequence[type[Pass]]) -> float:
    """GPU memory per output pixel of the targets the passes allocate and of their own textures."""
    targets = sum(4 if t.depth else t.components * DTYPE_BYTES[t.dtype] for t in targets_of(passes))
    return targets + sum(cls.own_bytes_per_pixel for cls in passes)


def targets_of(passes: Sequence[type[Pass]]) -> list[Target]:
    """Every target the passes allocate, in order."""
    return [w for cls in passes for w in cls.writes if isinstance(w, Target)]


def views_of(passes: Sequence[type[Pass]]) -> dict[str, tuple[View, str]]:
    """Every view name (aliases included) -> (View, owning pass name): the views of the pass that
    owns ``all`` (the lit frame) first, then the others in pass order."""
    out: dict[str, tuple[View, str]] = {}
    first = [cls for cls in passes if any(v.name == "all" for v in cls.views)]
    for cls in [*first, *(c for c in passes if c not in first)]:
        for v in cls.views:
            out[v.name] = (v, cls.name)
            for alias in v.aliases:
                out[alias] = (v, cls.name)
    return out
