"""Headless OpenGL renderer (moderngl, EGL: Mesa llvmpipe on a CPU, the GPU where there is one).

One main pass writes linear radiance, camera z (metres, 0 where nothing is hit) and the semantic class into
float targets, one draw call per material (each with its own specialised shader, see shaders.py), big
occluders first and near cells first; a sky pass fills the background; by day a shadow map from the sun
comes first.
Projection follows the OpenCV pinhole exactly: pixel (i, j) samples the ray through u=i, v=j.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from adfa.core.errors import UserError
from adfa.town import shaders
from adfa.town.lighting import LAMP_SHAPE, Lights, Sky
from adfa.town.solids import VERTEX_FLOATS, Geometry

NEAR = 0.1
SHADOW_HALF, SHADOW_SNAP = 85.0, 20.0  # metres
_FORMAT = "3f 3f 2f 4f 4f 4x 1f"  # the material id is known per draw call
_ATTRS = ("in_pos", "in_nrm", "in_uv", "in_a", "in_b", "in_cls")
_SHADOW_FORMAT = f"3f {(VERTEX_FLOATS - 3) * 4}x"
_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])
EGL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"


def create_context():
    """A standalone OpenGL 3.3 context on EGL, or a UserError naming the Debian packages that provide one."""
    try:
        import moderngl
    except ImportError as err:
        raise UserError(f"the night town needs moderngl ({err}); install the package with its dependencies") from None
    try:
        return moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as err:  # moderngl/glcontext raise plain Exceptions for a missing or broken EGL
        raise UserError(f"no usable headless OpenGL (EGL) for the night town renderer: {err}. On Debian/Ubuntu "
                        f"install: apt-get install {EGL_PACKAGES}") from None


def projection(K: np.ndarray, size: tuple[int, int], far: float) -> np.ndarray:
    """OpenGL projection reproducing u = fx X/Z + cx, v = fy Y/Z + cy at pixel centres i, j."""
    h, w = size
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    p = np.zeros((4, 4))
    p[0, 0], p[0, 2] = 2 * fx / w, 1 - 2 * (cx + 0.5) / w
    p[1, 1], p[1, 2] = 2 * fy / h, 2 * (cy + 0.5) / h - 1
    p[2, 2], p[2, 3] = -(far + NEAR) / (far - NEAR), -2 * far * NEAR / (far - NEAR)
    p[3, 2] = -1.0
    return p


def _look_at(eye, target, up) -> np.ndarray:
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _ortho(half: float, near: float, far: float) -> np.ndarray:
    m = np.eye(4)
    m[0, 0] = m[1, 1] = 1.0 / half
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def _visible_cells(mvp: np.ndarray, aabbs: np.ndarray) -> np.ndarray:
    """Cells whose boxes are not entirely outside one of the six clip planes of `mvp`."""
    planes = np.stack([mvp[3] + mvp[0], mvp[3] - mvp[0], mvp[3] + mvp[1], mvp[3] - mvp[1],
                       mvp[3] + mvp[2], mvp[3] - mvp[2]])
    pv = np.where(planes[None, :, :3] > 0, aabbs[:, None, 1], aabbs[:, None, 0])  # the most inside corner
    return np.all(np.einsum("cpk,pk->cp", pv, planes[:, :3]) + planes[None, :, 3] >= 0, axis=1)


def _ranges(mask: np.ndarray, ranges: np.ndarray) -> list[tuple[int, int]]:
    """Draw calls for the selected cells, merged where contiguous."""
    out: list[tuple[int, int]] = []
    for first, count in ranges[mask].tolist():
        if out and out[-1][0] + out[-1][1] == first:
            out[-1] = (out[-1][0], out[-1][1] + count)
        else:
            out.append((first, count))
    return out


def _near_first(mask: np.ndarray, mesh, eye: np.ndarray) -> dict[int, list[tuple[int, int]]]:
    """Draw calls per material for the selected cells, nearest first (early depth rejection)."""
    groups = np.nonzero(mask)[0]
    dist = np.linalg.norm(mesh.aabbs[groups].mean(axis=1)[:, :2] - eye[:2], axis=1)
    groups = groups[np.argsort(dist, kind="stable")]
    mats = mesh.mats[groups]
    return {int(m): mesh.ranges[groups[mats == m]].tolist() for m in np.unique(mats)}


@dataclasses.dataclass
class RenderOutput:
    radiance: np.ndarray  # (H, W, 3) float32 linear
    depth: np.ndarray     # (H, W) float32 camera z in metres, 0 where nothing is hit
    semantic: np.ndarray  # (H, W) uint8 class ids


def _f4(m) -> bytes:
    return np.ascontiguousarray(np.asarray(m, np.float32).T).tobytes()  # column-major for GLSL mat4


class _Mesh:
    """Triangles sorted by (material, cell) in one vertex buffer (`Geometry.cells`), with a vertex array per
    program that draws them."""

    def __init__(self, ctx, cells):
        self.verts, self.ranges, self.aabbs, self.mats = cells
        self.vbo = ctx.buffer(np.ascontiguousarray(self.verts, np.float32).tobytes())
        self.vaos: dict = {}

    def vao(self, ctx, prog, fmt=_FORMAT, attrs=_ATTRS):
        if prog not in self.vaos:
            self.vaos[prog] = ctx.vertex_array(prog, [(self.vbo, fmt, *attrs)], skip_errors=True)  # unused inputs
        return self.vaos[prog]

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        self.vbo.release()


class Renderer:
    def __init__(self, size: tuple[int, int], far: float, shadow_map: int = 1024):
        import moderngl

        self.mgl = moderngl
        self.size, self.far = tuple(size), far
        self.ctx = create_context()
        ctx = self.ctx
        self._programs: dict[tuple[int, bool], object] = {}
        self._sky = {night: ctx.program(vertex_shader=shaders.SKY_VS, fragment_shader=shaders.sky_fs(night))
                     for night in (False, True)}
        self.shadow = ctx.program(vertex_shader=shaders.SHADOW_VS, fragment_shader=shaders.SHADOW_FS)
        h, w = self.size
        self.targets = [ctx.texture((w, h), 4, dtype="f4"), ctx.texture((w, h), 2, dtype="f4")]
        self.fbo = ctx.framebuffer(color_attachments=self.targets, depth_attachment=ctx.depth_renderbuffer((w, h)))
        self.shadow_tex = ctx.depth_texture((shadow_map, shadow_map))
        self.shadow_tex.compare_func = "<="
        self.shadow_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.shadow_fbo = ctx.framebuffer(depth_attachment=self.shadow_tex)
        self.shadow_size = shadow_map
        quad = ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], np.float32).tobytes())
        self.sky_vaos = {night: ctx.vertex_array(prog, [(quad, "2f", "in_xy")]) for night, prog in self._sky.items()}
        self.static: _Mesh | None = None
        self._shadow_key = None

    def _program(self, material: int, night: bool):
        """The main-pass program of one material by day or night, compiled on first use."""
        key = (material, night)
        if key not in self._programs:
            self._programs[key] = self.ctx.program(vertex_shader=shaders.MAIN_VS,
                                                   fragment_shader=shaders.main_fs(material, night))
        return self._programs[key]

    def set_geometry(self, geometry: Geometry) -> None:
        """Upload the static solids once per scene."""
        if self.static is not None:
            self.static.release()
        self._shadow_key = None
        self.static = _Mesh(self.ctx, geometry.cells())

    @staticmethod
    def _apply(prog, uniforms: dict) -> None:
        """Set the uniforms this program uses: bytes are written raw (matrices, arrays), others by value."""
        for name, value in uniforms.items():
            member = prog.get(name, None)  # (`name in prog` scans all members)
            if member is not None:
                if isinstance(value, bytes):
                    member.write(value)
                else:
                    member.value = value

    @staticmethod
    def _light_uniforms(lights: Lights) -> dict:
        """Up to MAX_LIGHTS lights, headlight beams first (the shader unrolls each kind's lobe)."""
        lights = lights.first(shaders.MAX_LIGHTS)
        beam = np.all(lights.shape == (shaders.BEAM_EXPONENT, 0.0), axis=1)
        if not np.all(beam | np.all(lights.shape == LAMP_SHAPE, axis=1)):
            raise ValueError(f"the shader draws headlight beams and street lamps only, not lobes {lights.shape}")
        order = np.argsort(~beam, kind="stable")
        out = {"u_nbeam": int(beam.sum()), "u_nl": len(lights)}
        for name, arr in (("u_lpos", lights.pos), ("u_ldir", lights.dir), ("u_lrgb", lights.rgb)):
            full = np.zeros((shaders.MAX_LIGHTS, 3), np.float32)
            full[: len(lights)] = arr[order]
            out[name] = full.tobytes()
        return out

    def render(self, t_world_camera: np.ndarray, K: np.ndarray, sky: Sky, lights: Lights, moving=None) -> RenderOutput:
        """Render one frame from `t_world_camera` (image axes); `moving` is an extra Geometry (oncoming cars)."""
        mgl, ctx = self.mgl, self.ctx
        mesh = self.static
        view = _GL_FROM_CV @ np.linalg.inv(t_world_camera)
        proj = projection(K, self.size, self.far)
        mvp = proj @ view
        extra = _Mesh(ctx, moving.cells()) if moving is not None and moving.solid_count else None
        ctx.enable(mgl.DEPTH_TEST | mgl.CULL_FACE)
        ctx.depth_func = "<"
        use_shadow = not sky.night
        uniforms = {"u_view": _f4(view), "u_proj": _f4(proj), "u_cam": tuple(t_world_camera[:3, 3]),
                    "u_sun_dir": sky.sun_dir, "u_sun_rgb": sky.sun_rgb, "u_sky_rgb": sky.sky_rgb,
                    "u_ground_rgb": sky.ground_rgb, "u_ambient": sky.ambient, "u_use_shadow": int(use_shadow),
                    **self._light_uniforms(lights)}
        if use_shadow:
            shadow_mat = self._shadow_pass(t_world_camera, np.array(sky.sun_dir))
            uniforms.update(u_shadow_mat=_f4(shadow_mat), u_shadow_texel=1.0 / self.shadow_size, u_shadow=0)
            self.shadow_tex.use(location=0)
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        eye = t_world_camera[:3, 3]
        calls = [(mesh, _near_first(_visible_cells(mvp, mesh.aabbs), mesh, eye))]
        if extra is not None:
            calls.append((extra, _near_first(np.ones(len(extra.mats), bool), extra, eye)))
        for material in shaders.DRAW_ORDER:
            if not any(material in lists for _, lists in calls):
                continue
            prog = self._program(material, sky.night)
            self._apply(prog, uniforms)
            for m, lists in calls:
                for first, count in lists.get(material, ()):
                    m.vao(ctx, prog).render(mgl.TRIANGLES, vertices=count, first=first)
        if extra is not None:
            extra.release()
        ctx.depth_func = "<="
        sky_prog = self._sky[sky.night]
        self._apply(sky_prog, {"u_sun_dir": sky.sun_dir, "u_sun_rgb": sky.sun_rgb,
                               "u_inv_viewproj": _f4(np.linalg.inv(mvp))})
        self.sky_vaos[sky.night].render(mgl.TRIANGLES)
        h, w = self.size
        rad = np.frombuffer(self.fbo.read(components=4, attachment=0, dtype="f4"), np.float32).reshape(h, w, 4)
        aux = np.frombuffer(self.fbo.read(components=2, attachment=1, dtype="f4"), np.float32).reshape(h, w, 2)
        rad, aux = rad[::-1], aux[::-1]
        return RenderOutput(np.ascontiguousarray(rad[..., :3]), np.ascontiguousarray(aux[..., 0]),
                            np.rint(aux[..., 1]).astype(np.uint8))

    def _shadow_pass(self, t_world_camera, sun_dir) -> np.ndarray:
        """Sun depth map of the static town around a target ahead of the camera, snapped to a 20 m grid so
        that it is re-rendered only when the target moves to another grid point (moving cars cast no shadow)."""
        fwd = t_world_camera[:3, 2].copy()
        fwd[2] = 0.0
        fwd /= max(np.linalg.norm(fwd), 1e-9)
        target = np.round((t_world_camera[:3, 3] + fwd * 50.0) / SHADOW_SNAP) * SHADOW_SNAP
        target[2] = 0.0
        up = np.array([0.0, 0.0, 1.0]) if abs(sun_dir[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
        light_mvp = _ortho(SHADOW_HALF, 1.0, 800.0) @ _look_at(target + sun_dir * 400.0, target, up)
        key = (tuple(target), tuple(sun_dir))
        if key == self._shadow_key:
            return light_mvp
        self._shadow_key = key
        self.shadow_fbo.use()
        self.shadow_fbo.clear(depth=1.0)
        self.ctx.disable(self.mgl.CULL_FACE)
        self.shadow["u_mvp"].write(_f4(light_mvp))
        mesh = self.static
        vao = mesh.vao(self.ctx, self.shadow, _SHADOW_FORMAT, ("in_pos",))
        for first, count in _ranges(_visible_cells(light_mvp, mesh.aabbs), mesh.ranges):
            vao.render(self.mgl.TRIANGLES, vertices=count, first=first)
        self.ctx.enable(self.mgl.CULL_FACE)
        return light_mvp

    def release(self) -> None:
        self.ctx.release()
