"""The renderer: a model on the GPU, drawn per vertex, per fragment, or into a G-buffer, one draw per material."""
from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, replace

import numpy as np

from meshes import Material, Model, limits

from .context import GLContext
from .effects import Effects, effects_for
from .errors import ShadingError
from .programs import ProgramCache
from .sampling import SINGLE, Sampling
from .scene import Camera, Scene, camera_for

MODES = ("vertex", "fragment")
_PROGRAM_FILES = {"vertex": ("vertex_lit.vert", "vertex_lit.frag"),
                  "fragment": ("fragment_lit.vert", "fragment_lit.frag"),
                  "gbuffer": ("fragment_lit.vert", "gbuffer.frag")}


def apply_overrides(material: Material, scene: Scene) -> Material:
    """The material with the scene's [materials.NAME] override applied."""
    override = scene.materials.get(material.name)
    if not override:
        return material
    try:
        return replace(material, **override)
    except (TypeError, ValueError) as e:
        raise ShadingError(f"{scene.source}: materials.{material.name}: {e}") from None


@dataclass
class _Group:
    material: Material
    index: int
    ibo: object
    count: int
    centroids: np.ndarray | None  # (m, 3) model space, translucent groups only (for sorting)
    triangles: np.ndarray | None  # (m, 3) uint32, translucent groups only
    parts: tuple = ()             # (part index, first index, index count) of each part in the index buffer


class GPUMesh:
    """A model uploaded once: one vertex buffer for all parts, one index buffer per material."""

    def __init__(self, ctx, model: Model, scene: Scene, frame: tuple | None = None):
        self.model = model
        positions, triangles, normals = model.merged()
        self.vbo = ctx.buffer(np.hstack([positions, normals]).astype("f4").tobytes())
        offsets = np.cumsum([0] + [p.triangle_count for p in model.parts])
        by_material: dict[tuple, list[int]] = {}
        for i, part in enumerate(model.parts):
            by_material.setdefault(part.material.key, []).append(i)
        self.groups: list[_Group] = []
        for index, part_ids in enumerate(by_material.values()):
            tris = np.concatenate([triangles[offsets[i]:offsets[i + 1]] for i in part_ids])
            material = apply_overrides(model.parts[part_ids[0]].material, scene)
            translucent = material.opacity < 1.0
            centroids = positions[tris].astype(np.float64).mean(axis=1) if translucent else None
            counts = [3 * model.parts[i].triangle_count for i in part_ids]
            ranges = tuple(zip(part_ids, np.cumsum([0] + counts[:-1]).tolist(), counts))
            self.groups.append(_Group(material, index, ctx.buffer(tris.astype("u4").tobytes()), tris.size,
                                      centroids, tris if translucent else None, ranges))
        self.materials = [g.material for g in self.groups]
        self.triangle_count = model.triangle_count
        self.vertex_count = model.vertex_count
        # What the camera frames: given (the original model's, so that every level of a ladder is seen by the
        # same camera), or this model's own body (meshes.framing).
        self.center, self.radius = (frame or model.frame)[:2]
        self._ctx = ctx
        self._vaos: dict[tuple, object] = {}
        self._sorted: dict[tuple, object] = {}

    def vao(self, program, group: _Group, ibo=None):
        key = (id(program), group.index, id(ibo))
        vao = self._vaos.get(key)
        if vao is None:
            # A program without a diffuse or specular term never reads the normal: the compiler drops the
            # attribute, so the buffer's normals are skipped rather than bound.
            layout = ("3f 3f", "in_position", "in_normal") if "in_normal" in program else ("3f 12x", "in_position")
            vao = self._vaos[key] = self._ctx.vertex_array(program, [(self.vbo, *layout)],
                                                           index_buffer=ibo or group.ibo, index_element_size=4)
        return vao

    def sorted_ibo(self, group: _Group, modelview: np.ndarray, key: tuple):
        """The group's triangles back to front for this model-view (made once per view)."""
        ibo = self._sorted.get((group.index, key))
        if ibo is None:
            depth = group.centroids @ modelview[2, :3] + modelview[2, 3]  # view-space z, more negative = farther
            order = np.argsort(depth, kind="stable")
            ibo = self._sorted[(group.index, key)] = self._ctx.buffer(group.triangles[order].astype("u4").tobytes())
        return ibo

    def release(self) -> None:
        for vao in self._vaos.values():
            vao.release()
        for buf in [self.vbo, *(g.ibo for g in self.groups), *self._sorted.values()]:
            buf.release()
        self._vaos.clear()
        self._sorted.clear()

    def __enter__(self) -> "GPUMesh":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


@dataclass(frozen=True)
class FrameSetup:
    """Matrices for one view of one mesh, composed in float64 and cast to float32 once."""

    camera: Camera
    modelview: np.ndarray      # (4, 4) float64
    normal_matrix: np.ndarray  # (3, 3) float64, inverse-transpose of the model-view's upper 3x3
    mirrored: bool
    uniforms: dict             # name -> bytes, shared by every program


def _check_model_matrix(model_matrix) -> np.ndarray:
    m = np.asarray(model_matrix if model_matrix is not None else np.eye(4), dtype=np.float64)
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise ShadingError(f"model matrix must be a finite (4, 4) array, got shape {m.shape}")
    if np.any(m[3] != (0, 0, 0, 1)):
        raise ShadingError("model matrix must be affine: its last row must be (0, 0, 0, 1)")
    linear = m[:3, :3]
    scale = np.abs(linear).max()
    det = np.linalg.det(linear)
    if scale == 0 or abs(det) <= 1e-9 * scale ** 3:
        raise ShadingError(f"model matrix is singular (det {det:.3g}): it flattens the model, so normals are "
                           "undefined; give an invertible matrix")
    return m


def _material_uniforms(program, group: _Group) -> list:
    """(uniform, value) of the group's material for the uniforms this program has."""
    m = group.material
    values = (("u_ka", m.ka), ("u_kd", m.kd), ("u_ks", m.ks), ("u_ns", m.ns), ("u_opacity", m.opacity),
              ("u_material_index", float(group.index)))
    return [(program[name], value) for name, value in values if name in program]


@dataclass(eq=False)
class PreparedFrame:
    """A frame ready to draw (Renderer.prepare): draw() clears the target, draws each group with its material
    uniforms (opaque, then translucent back to front, blended, without depth writes) and resolves the samples;
    it works nothing out. The per-frame uniforms are written when another frame used the program since."""

    renderer: "Renderer"
    mode: str
    program: object
    uniforms: list             # (uniform, bytes)
    own: "_Target | None"      # the renderer's target for the mode, or None when drawing into a given fbo
    target: object             # the framebuffer drawn into
    clear: tuple
    mirrored: bool
    opaque: list               # (vertex array, index count, [(uniform, value)])
    translucent: list          # likewise, back to front

    def draw(self) -> None:
        import moderngl
        start = time.perf_counter()
        r, ctx = self.renderer, self.renderer.ctx
        if r._uniform_owner.get(id(self.program)) is not self:
            for uniform, data in self.uniforms:
                uniform.write(data)
            r._uniform_owner[id(self.program)] = self
        self.target.use()
        self.target.depth_mask = True
        self.target.clear(*self.clear, depth=1.0)
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.front_face = "cw" if self.mirrored else "ccw"
        _draw_groups(self.opaque)
        if self.translucent:
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
            self.target.depth_mask = False
            _draw_groups(self.translucent)
            self.target.depth_mask = True
            ctx.disable(moderngl.BLEND)
        ctx.front_face = "ccw"
        if self.own is not None:
            self.own.resolve()
            r._last_mode = self.mode
        r.last_draw_calls = len(self.opaque) + len(self.translucent)
        r.last_submit_s = r.submit_s[self.mode] = time.perf_counter() - start


def _draw_groups(groups: list) -> None:
    import moderngl
    for vao, count, materials in groups:
        for uniform, value in materials:
            uniform.value = value
        vao.render(moderngl.TRIANGLES, vertices=count)


class _Target:
    """Where frames are drawn for one sampling, and the native-size framebuffer they end in (`fbo`).

    single: drawn straight into `fbo`. msaa: drawn into a multisampled framebuffer, resolved into `fbo` by
    glBlitFramebuffer. ssaa: drawn into a texture `factor` times wider and higher, box-filtered into `fbo` by
    a resolve pass (glsl/resolve.frag). The resolve is part of every frame, timed frames included.
    """

    def __init__(self, ctx, programs: ProgramCache, size: tuple[int, int], sampling: Sampling):
        self.ctx, self.sampling, self.size = ctx, sampling, size
        if sampling.kind == "msaa" and sampling.samples > ctx.max_samples:
            raise ShadingError(f"{sampling.name}: this GL ({ctx.info.get('GL_RENDERER')}) allows at most "
                               f"{ctx.max_samples} MSAA samples; ask for msaa{ctx.max_samples} or fewer")
        k = sampling.factor
        big = (size[0] * k, size[1] * k)
        if max(big) > limits.MAX_FRAMEBUFFER_SIDE:
            raise ShadingError(f"{sampling.name} at {size[0]}x{size[1]} draws {big[0]}x{big[1]} pixels, over "
                               f"the {limits.MAX_FRAMEBUFFER_SIDE} a side GL allows; use a smaller size or fewer "
                               "samples")
        self._objects = []
        self.fbo = self._framebuffer(self._make(ctx.renderbuffer, size, 4), self._make(ctx.depth_renderbuffer, size))
        self.draw_fbo, self._resolve_vao, self._texture = self.fbo, None, None
        if sampling.kind == "msaa":
            n = sampling.samples
            self.draw_fbo = self._framebuffer(self._make(ctx.renderbuffer, size, 4, samples=n),
                                              self._make(ctx.depth_renderbuffer, size, samples=n))
        elif sampling.kind == "ssaa":
            self._texture = self._make(ctx.texture, big, 4)
            self.draw_fbo = self._framebuffer(self._texture, self._make(ctx.depth_renderbuffer, big))
            program = programs.get("resolve.vert", "resolve.frag", {"FACTOR": k})
            program["u_samples"].value = 0
            self._resolve_vao = self._make(ctx.vertex_array, program, [])

    def _make(self, factory, *args, **kwargs):
        obj = factory(*args, **kwargs)
        self._objects.append(obj)
        return obj

    def _framebuffer(self, color, depth):
        return self._make(self.ctx.framebuffer, color_attachments=[color], depth_attachment=depth)

    def resolve(self) -> None:
        """Bring the drawn samples down to one a pixel in `fbo` (nothing to do for one sample)."""
        import moderngl
        if self.sampling.kind == "msaa":
            self.ctx.copy_framebuffer(self.fbo, self.draw_fbo)
        elif self.sampling.kind == "ssaa":
            self.fbo.use()
            self.ctx.disable(moderngl.DEPTH_TEST)
            self._texture.use(0)
            self._resolve_vao.render(moderngl.TRIANGLES, vertices=3)
            self.ctx.enable(moderngl.DEPTH_TEST)

    def release(self) -> None:
        for obj in reversed(self._objects):
            obj.release()
        self._objects.clear()


def picture_memory(size: tuple[int, int], sampling: Sampling) -> int:
    """Bytes a Renderer of `size` at `sampling` allocates for its pictures: per mode a target (a native-size
    RGBA8 + depth framebuffer, and the multisampled or supersampled one it is drawn in), at
    meshes.limits.PICTURE_BYTES_PER_SAMPLE a sample (which counts the read-back too), and a float64 RGB copy
    of the read-back picture (24 bytes a pixel)."""
    from meshes.limits import PICTURE_BYTES_PER_SAMPLE
    w, h = (int(v) for v in size)
    drawn = 1 + (sampling.samples if sampling.kind != "single" else 0)
    return w * h * (len(MODES) * drawn * PICTURE_BYTES_PER_SAMPLE + 3 * 8)


def check_picture_memory(size: tuple[int, int], sampling: Sampling = SINGLE) -> None:
    """Refuse (meshes.limits.LimitError, one line naming the size and the figures), before any GL work, a
    picture whose framebuffers (picture_memory) would not fit in the memory this machine has free."""
    from meshes.limits import check_memory
    w, h = (int(v) for v in size)
    check_memory(picture_memory((w, h), sampling), f"a {w}x{h} picture at sampling {sampling.name}",
                 "give a smaller size or fewer samples")


class Renderer:
    """Draws GPUMeshes of a scene into an offscreen RGBA8 framebuffer of `size` (width, height), with
    `sampling` samples a pixel (shading.sampling: one, MSAA or SSAA; read() returns the resolved picture)."""

    def __init__(self, gl: GLContext, scene: Scene, size: tuple[int, int] | None = None,
                 sampling: Sampling = SINGLE):
        self.gl, self.scene = gl, scene
        self.ctx = gl.ctx
        self.size = tuple(int(v) for v in (size or scene.resolution))
        if min(self.size) < 1 or max(self.size) > limits.MAX_FRAMEBUFFER_SIDE:
            raise ShadingError(f"render size must be 1..{limits.MAX_FRAMEBUFFER_SIDE} pixels a side, got "
                               f"{self.size[0]}x{self.size[1]}")
        check_picture_memory(self.size, sampling)
        self.sampling = sampling
        self.programs = ProgramCache(self.ctx)
        # One target per mode, made on its first frame, so that each mode's last frame stays readable after
        # interleaved timing. With several samples one is made here, so that a sampling GL refuses fails at once.
        self._targets = {} if sampling.kind == "single" else {
            MODES[0]: _Target(self.ctx, self.programs, self.size, sampling)}
        self._last_mode = MODES[0]
        self._gbuffer = self._ids = None
        self._gbuffer_objects: list = []
        self._query = None
        self._uniform_owner: dict[int, object] = {}  # id(program) -> the prepared frame whose uniforms it holds
        self.last_draw_calls = 0
        self.last_submit_s = 0.0
        self.submit_s: dict[str, float] = {}  # mode -> CPU time to issue its last frame
        # Per mesh (weakly: a released mesh's id() can come back for the next one), per view and model matrix.
        self._setups: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    # Setup -------------------------------------------------------------------------------------------------
    def upload(self, model: Model, frame: tuple | None = None) -> GPUMesh:
        """The model on the GPU; `frame` (center, radius), in the model's frame, fixes what the camera frames
        (default: meshes.framing of this model)."""
        return GPUMesh(self.ctx, model, self.scene, frame)

    def effects(self, mesh: GPUMesh) -> Effects:
        """The terms this scene calls for on this mesh's materials."""
        return effects_for(self.scene, mesh.materials)

    def setup(self, mesh: GPUMesh, view: int = 0, model_matrix=None) -> FrameSetup:
        """Matrices and light uniforms for a view; cached per (mesh, view, model matrix)."""
        if not 0 <= view < len(self.scene.views):
            raise ShadingError(f"view {view} does not exist; the scene has views 0..{len(self.scene.views) - 1}")
        m = _check_model_matrix(model_matrix)
        key = (view, m.tobytes())
        cached = self._setups.setdefault(mesh, {}).get(key)
        if cached is not None:
            return cached
        linear = m[:3, :3]
        center = m[:3, :3] @ mesh.center + m[:3, 3]
        radius = mesh.radius * np.linalg.svd(linear, compute_uv=False).max()
        camera = camera_for(self.scene.views[view], center, radius, self.size[0] / self.size[1])
        modelview = camera.view @ m  # float64: a model far from the origin meets a camera just as far
        normal_matrix = np.linalg.inv(modelview[:3, :3]).T
        eye_distance = np.linalg.norm(camera.eye - center)
        positions, colors = [], []
        for light in self.scene.lights:
            p = np.asarray(light.position, dtype=np.float64)
            if light.space != "view":  # world space is the file's units; the positions were re-centred
                p = (camera.view @ np.append(mesh.model.to_local(p[None])[0], 1.0))[:3]
            positions.append(p)
            li = light.radiance
            if self.scene.attenuation:  # Li at the model's centre is the light's own radiance
                li = li * (self.scene.attenuation_distance * eye_distance) ** 2
            colors.append(li)
        uniforms = {
            "u_modelview": modelview.T.astype("f4").tobytes(),
            "u_projection": camera.projection.T.astype("f4").tobytes(),
            "u_normal_matrix": normal_matrix.T.astype("f4").tobytes(),
            "u_light_position": np.asarray(positions, "f4").tobytes(),
            "u_light_color": np.asarray(colors, "f4").tobytes(),
            "u_ambient": np.asarray(self.scene.ambient, "f4").tobytes(),
            "u_coefficients": np.asarray(self.scene.coefficients, "f4").tobytes(),
        }
        setup = FrameSetup(camera, modelview, normal_matrix, bool(np.linalg.det(linear) < 0), uniforms)
        self._setups[mesh][key] = setup
        return setup

    def program(self, mode: str, effects: Effects, extra_defines: dict | None = None):
        if mode not in _PROGRAM_FILES:
            raise ShadingError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        defines = effects.defines() | dict(extra_defines or {})
        return self.programs.get(*_PROGRAM_FILES[mode], defines)

    # Drawing -----------------------------------------------------------------------------------------------
    def prepare(self, mesh: GPUMesh, mode: str, view: int = 0, *, effects: Effects | None = None,
                model_matrix=None, background=None) -> "PreparedFrame":
        """One frame with everything that does not change between its draws worked out (effects, matrices,
        program and uniforms, target, vertex arrays, translucent order): its draw() issues GL calls only, which
        is what a timed frame must hold. `background` replaces the scene's (black for a specular-only pass,
        whose picture must hold nothing but the specular term)."""
        fx = effects or self.effects(mesh)
        setup = self.setup(mesh, view, model_matrix)
        program = self.program(mode, fx)
        # gbuffer draws into the G-buffer gbuffer() makes; the modes into their own target
        own, fbo = (None, self._gbuffer) if mode == "gbuffer" else (self._target_of(mode), None)
        if mode == "gbuffer":  # coverage is the position's w: clear everything to 0
            clear = (0.0, 0.0, 0.0, 0.0)
        else:
            bg = self.scene.background if background is None else background
            clear = (bg[0], bg[1], bg[2], 1.0)
        opaque = [g for g in mesh.groups if g.material.opacity >= 1.0 or mode == "gbuffer"]
        translucent = [g for g in mesh.groups if g.material.opacity < 1.0 and mode != "gbuffer"]
        if not fx.blend:  # a variant without blending draws them as opaque
            opaque, translucent = opaque + translucent, []
        mv = setup.modelview
        depth = {g.index: float(np.mean(g.centroids @ mv[2, :3] + mv[2, 3])) for g in translucent}
        back_to_front = sorted(translucent, key=lambda g: depth[g.index])
        key = (view, mv.tobytes())
        return PreparedFrame(
            self, mode, program, [(program[n], data) for n, data in setup.uniforms.items() if n in program],
            own, own.draw_fbo if own is not None else fbo, clear, setup.mirrored,
            [(mesh.vao(program, g), g.count, _material_uniforms(program, g)) for g in opaque],
            [(mesh.vao(program, g, mesh.sorted_ibo(g, mv, key)), g.count, _material_uniforms(program, g))
             for g in back_to_front])

    def draw(self, mesh: GPUMesh, mode: str, view: int = 0, **kwargs) -> None:
        """Clear and draw one frame (not waiting for the GPU) and resolve its samples: prepare(...).draw()."""
        self.prepare(mesh, mode, view, **kwargs).draw()

    def _target_of(self, mode: str) -> _Target:
        if mode not in MODES:
            raise ShadingError(f"mode {mode!r}: draw 'vertex' or 'fragment' (the G-buffer through gbuffer())")
        target = self._targets.get(mode)
        if target is None:
            target = self._targets[mode] = _Target(self.ctx, self.programs, self.size, self.sampling)
        return target

    def finish(self) -> None:
        self.ctx.finish()

    def timer_query(self):
        """The renderer's one GL timer query (made on first use, reused by every frame, released with the
        renderer), or None where the driver has none."""
        if self._query is None:
            try:
                self._query = self.ctx.query(time=True)
            except Exception:
                self._query = False
        return self._query or None

    @property
    def fbo(self):
        """The resolved framebuffer of the mode drawn last (of the first mode before any frame)."""
        return self._target_of(self._last_mode).fbo

    def read_u8(self, mode: str | None = None) -> np.ndarray:
        """The last frame of `mode` (default: the mode drawn last), resolved, as (height, width, 3) uint8, top
        row first."""
        w, h = self.size
        mode = mode or self._last_mode
        if mode not in self._targets:
            raise ShadingError(f"no frame of mode {mode!r} has been drawn; draw one of {', '.join(MODES)} first")
        data = self._targets[mode].fbo.read(components=3, dtype="f1")
        return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)[::-1]

    def read(self, mode: str | None = None) -> np.ndarray:
        """As read_u8, as float32 in [0, 1]."""
        return self.read_u8(mode).astype(np.float32) / 255.0

    def render(self, mesh: GPUMesh, mode: str, view: int = 0, **kwargs) -> np.ndarray:
        """Draw and read back one frame: (height, width, 3) float32 in [0, 1]."""
        self.draw(mesh, mode, view, **kwargs)
        return self.read()

    def gbuffer(self, mesh: GPUMesh, view: int = 0, *, model_matrix=None) -> dict:
        """View-space position, interpolated normal, facing and material index per pixel, in float32.

        Returns arrays (height, width, ...) top row first: position (3), normal (3, not normalized), facing
        (+1 front, -1 back), material (int, index into mesh.materials), covered (bool). Translucent parts are
        drawn as opaque here.
        """
        w, h = self.size
        if self._gbuffer is None:
            textures = [self.ctx.texture(self.size, 4, dtype="f4") for _ in range(3)]
            depth = self.ctx.depth_renderbuffer(self.size)
            self._gbuffer = self.ctx.framebuffer(color_attachments=textures, depth_attachment=depth)
            self._gbuffer_objects = [self._gbuffer, *textures, depth]
        self.draw(mesh, "gbuffer", view, effects=self.effects(mesh), model_matrix=model_matrix)
        planes = []
        for i in range(3):
            data = self._gbuffer.read(components=4, dtype="f4", attachment=i)
            planes.append(np.frombuffer(data, dtype=np.float32).reshape(h, w, 4)[::-1])
        position, normal, material = planes
        covered = position[..., 3] > 0.5
        return {"position": position[..., :3].copy(), "normal": normal[..., :3].copy(),
                "facing": normal[..., 3].copy(), "material": np.rint(material[..., 0]).astype(int),
                "covered": covered}

    def part_ids(self, mesh: GPUMesh, view: int = 0) -> np.ndarray:
        """Which part covers each pixel: (height, width) int32 index into mesh.model.parts, -1 where none does,
        top row first. Drawn at this renderer's size with one sample a pixel; translucent parts count as opaque
        (the front-most surface is the part that covers the pixel)."""
        import moderngl
        w, h = self.size
        if self._ids is None:
            color, depth = self.ctx.renderbuffer(self.size, 4), self.ctx.depth_renderbuffer(self.size)
            self._ids = self.ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
            self._gbuffer_objects += [self._ids, color, depth]
        setup = self.setup(mesh, view)
        program = self.programs.get(_PROGRAM_FILES["fragment"][0], "part_id.frag", {})
        for name in ("u_modelview", "u_projection"):
            program[name].write(setup.uniforms[name])
        self._uniform_owner.pop(id(program), None)
        self._ids.use()
        self._ids.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        for group in mesh.groups:
            vao = mesh.vao(program, group)
            for part, first, count in group.parts:
                program["u_part"].value = part + 1
                vao.render(moderngl.TRIANGLES, vertices=count, first=first)
        data = np.frombuffer(self._ids.read(components=3, dtype="f1"), dtype=np.uint8).reshape(h, w, 3)[::-1]
        return data.astype(np.int32) @ np.array([1, 256, 65536], dtype=np.int32) - 1

    def float64_shading(self, mesh: GPUMesh, view: int = 0, *, model_matrix=None, effects: Effects | None = None):
        """The float64 evaluation of the lighting at every covered pixel of the G-buffer.

        Returns (image (height, width, 3) float64 clamped to [0, 1] with the background elsewhere, covered).
        """
        from . import reference as ref
        g = self.gbuffer(mesh, view, model_matrix=model_matrix)
        fx = effects or self.effects(mesh)
        setup = self.setup(mesh, view, model_matrix)
        covered = g["covered"]
        p, raw, facing = g["position"][covered], g["normal"][covered], g["facing"][covered]
        idx = g["material"][covered]
        mats = mesh.materials
        table = {k: np.array([getattr(m, k) for m in mats], dtype=np.float64) for k in ("ka", "kd", "ks", "ns")}
        n = ref.fragment_normal(p, raw, facing, fx.two_sided)
        lights = np.frombuffer(setup.uniforms["u_light_position"], "f4").reshape(-1, 3).astype(np.float64)
        colors = np.frombuffer(setup.uniforms["u_light_color"], "f4").reshape(-1, 3).astype(np.float64)
        surface = ref.Surface(*(table[k][idx] for k in ("ka", "kd", "ks", "ns")))
        lit = ref.shade(p, n, surface, ref.Lights(lights, colors, self.scene.ambient, self.scene.coefficients),
                        effects=fx)
        image = np.empty(covered.shape + (3,))
        image[:] = self.scene.background
        image[covered] = np.clip(lit, 0.0, 1.0)
        return image, covered

    def release(self) -> None:
        for target in self._targets.values():
            target.release()
        self.programs.release()
        for obj in self._gbuffer_objects:
            obj.release()
        if self._query:
            self._query.release()
        self._gbuffer_objects, self._gbuffer, self._ids, self._query = [], None, None, None
        self._uniform_owner.clear()

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.release()
