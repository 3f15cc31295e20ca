"""Rendering on llvmpipe: both modes, the float64 reference on the same pixels, and the hard cases."""
import numpy as np
import pytest

import meshes
from meshes import Material, Model, Part
from meshes.procedural import sphere
from shading import Effects, Light, Renderer, Scene, ShaderCompileError, ShadingError, View
from shading.programs import ProgramCache, preprocess
from shading.scene import camera_for

SIZE = (160, 120)


def ball(**material):
    base = dict(kd=(0.6, 0.5, 0.4), ks=(0.8, 0.8, 0.8), ns=40.0)
    base.update(material)
    p = sphere(32).parts[0]
    return Model("ball", (Part("ball", p.positions, p.triangles, p.normals, Material("ball", **base)),))


def quad(normals, z=0.0, material=None, size=1.0):
    positions = np.array([[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]], float) * [size, size, 1]
    mat = material or Material("quad", kd=(0.7, 0.7, 0.7), ks=(0.5, 0.5, 0.5), ns=20.0)
    return Part("quad", positions, [[0, 1, 2], [0, 2, 3]], normals, mat)


def check_against_reference(renderer, mesh, view=0, **kwargs):
    """Per-fragment GL against float64 on the same pixels: finite, within 2/255 on >= 99.9% of covered."""
    fx = kwargs.pop("effects", None) or renderer.effects(mesh).without("blend")
    image = renderer.render(mesh, "fragment", view, effects=fx, **kwargs)
    ref, covered = renderer.float64_shading(mesh, view, effects=fx, **kwargs)
    assert np.isfinite(image).all()
    assert covered.sum() > 100, "the model is not in the picture"
    err = np.abs(image - ref).max(axis=2)[covered]
    assert (err <= 2 / 255 + 1e-6).mean() >= 0.999, f"max error {err.max() * 255:.1f}/255"
    return image, ref, covered


def test_context_records_the_renderer(gl):
    info = gl.ctx.info
    assert (gl.renderer, gl.vendor, gl.version) == (info["GL_RENDERER"], info["GL_VENDOR"], info["GL_VERSION"])
    assert gl.fingerprint == {"gl_renderer": info["GL_RENDERER"], "gl_vendor": info["GL_VENDOR"],
                              "gl_version": info["GL_VERSION"]}


def test_both_modes_draw_the_car_with_one_draw_per_material(ctx_gl, tmp_path):
    car = meshes.load("builtin:car")
    r = Renderer(ctx_gl, Scene(), SIZE)
    mesh = r.upload(car)
    vertex, fragment = r.render(mesh, "vertex"), r.render(mesh, "fragment")
    assert r.last_draw_calls == len(car.materials)
    assert r.last_submit_s > 0
    background = np.asarray(Scene().background, np.float32)
    assert (np.abs(fragment - background).max(axis=2) > 0.05).mean() > 0.1  # the car covers the picture
    assert 0 < np.abs(vertex - fragment).mean() < 0.05
    r.release()


def test_fragment_matches_the_float64_reference_on_the_car(ctx_gl):
    r = Renderer(ctx_gl, Scene(), SIZE)
    mesh = r.upload(meshes.load("builtin:car"))
    for view in range(len(Scene().views)):
        check_against_reference(r, mesh, view)


def test_vertex_mode_approaches_fragment_mode_with_subdivision(ctx_gl):
    r = Renderer(ctx_gl, Scene(views=(View(20, 10, distance=2.2),)), SIZE)
    model = sphere(8)
    levels = meshes.lod_ladder(model, (1, 4, 16), use_cache=False)
    errors = []
    for level in levels:
        mesh = r.upload(level.model)
        errors.append(np.abs(r.render(mesh, "vertex") - r.render(mesh, "fragment")).mean())
    assert errors[0] > errors[1] > errors[2]


# Hard cases -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("ns", [0.0, 1e4, 1e5])
def test_extreme_specular_exponents(ctx_gl, ns):
    # Ns = 0: pow(0, 0) is undefined in GLSL; ours is 1, so the specular term is Ks wherever n.l > 0.
    r = Renderer(ctx_gl, Scene(views=(View(0, 0),)), SIZE)
    image, ref, covered = check_against_reference(r, r.upload(ball(ns=ns)))
    assert np.isfinite(image).all()


def test_no_specular_on_the_unlit_side(ctx_gl):
    # A light behind the ball (world space): the half of the ball seen by the camera has n.l <= 0 and n.h can
    # be <= 0; those pixels get ambient only.
    scene = Scene(views=(View(0, 0),), lights=(Light((0, 0, -10), space="world"),), ambient=(0.1, 0.1, 0.1))
    r = Renderer(ctx_gl, scene, SIZE)
    model = ball(ka=(0.5, 0.5, 0.5))
    mesh = r.upload(model)
    image, ref, covered = check_against_reference(r, mesh)
    center = image[SIZE[1] // 2, SIZE[0] // 2]
    np.testing.assert_allclose(center, 0.05, atol=1 / 255)  # Ca*La*Ka = 0.1*0.5


def test_zero_length_interpolated_normal(ctx_gl):
    # Opposite vertex normals across one triangle: the interpolated normal passes through zero inside it.
    normals = np.array([[0, 0, 1], [0, 0, -1], [0, 0, 1], [0, 0, -1]], float)
    model = Model("flip", (quad(normals),))
    r = Renderer(ctx_gl, Scene(views=(View(0, 0, distance=2.0),)), SIZE)
    for mode in ("vertex", "fragment"):
        assert np.isfinite(r.render(r.upload(model), mode)).all()
    check_against_reference(r, r.upload(model))


def test_light_at_the_surface_with_attenuation(ctx_gl):
    # A light on the quad's surface (view space): d -> 0 there; the clamp keeps it finite.
    scene = Scene(views=(View(0, 0, distance=3.0),), attenuation=True)
    r = Renderer(ctx_gl, scene, SIZE)
    model = Model("q", (quad(np.tile([0, 0, 1.0], (4, 1))),))
    mesh = r.upload(model)
    setup = r.setup(mesh, 0)
    surface_point = setup.modelview @ [0, 0, 0, 1]
    scene = Scene(views=scene.views, attenuation=True, lights=(Light(tuple(surface_point[:3]), intensity=1e-3),))
    r2 = Renderer(ctx_gl, scene, SIZE)
    mesh2 = r2.upload(model)
    for mode in ("vertex", "fragment"):
        assert np.isfinite(r2.render(mesh2, mode)).all()
    check_against_reference(r2, mesh2)


def _pixel_normals_exact(renderer, mesh, model_matrix):
    """Angle (degrees) between the G-buffer normal and the exact normal of the transformed unit sphere."""
    g = renderer.gbuffer(mesh, 0, model_matrix=model_matrix)
    setup = renderer.setup(mesh, 0, model_matrix)
    cov = g["covered"]
    q = g["position"][cov].astype(np.float64)
    mv = setup.modelview
    p_model = (np.linalg.inv(mv) @ np.c_[q, np.ones(len(q))].T).T[:, :3]
    exact = (np.linalg.inv(mv[:3, :3]).T @ p_model.T).T  # normal of the image of the sphere at p
    got = g["normal"][cov].astype(np.float64)
    if (g["facing"][cov] < 0).any():
        raise AssertionError("the outside of a closed sphere faces away")
    cos = (exact * got).sum(1) / np.linalg.norm(exact, axis=1) / np.linalg.norm(got, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


@pytest.mark.parametrize("name, matrix", [
    ("non-uniform scale", np.diag([3.0, 0.5, 1.0, 1.0])),
    ("shear", np.array([[1, 0.8, 0, 0], [0, 1, 0, 0], [0, 0.3, 1, 0], [0, 0, 0, 1]], float)),
    ("mirror", np.diag([-1.0, 1.0, 1.0, 1.0])),
    ("mirror and scale", np.diag([2.0, -0.7, 1.0, 1.0])),
])
def test_odd_model_matrices_give_the_exact_normals(ctx_gl, name, matrix):
    # Exact: the image of the unit sphere under M has, at M p, the normal M^-T p (here in view space).
    r = Renderer(ctx_gl, Scene(views=(View(30, 20),)), SIZE)
    mesh = r.upload(sphere(48))
    angles = _pixel_normals_exact(r, mesh, matrix)
    assert np.median(angles) < 0.5 and np.percentile(angles, 99) < 3.0, name
    check_against_reference(r, mesh, model_matrix=matrix)


def test_singular_model_matrix_is_a_clear_error(ctx_gl):
    r = Renderer(ctx_gl, Scene(), SIZE)
    mesh = r.upload(sphere(8))
    with pytest.raises(ShadingError, match="model matrix is singular"):
        r.render(mesh, "fragment", model_matrix=np.diag([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(ShadingError, match="must be affine"):
        r.render(mesh, "fragment", model_matrix=np.ones((4, 4)))


def test_model_far_from_the_origin_renders_the_same(ctx_gl):
    # Composing model-view in float64 cancels the 1e5 translation before anything reaches float32.
    r = Renderer(ctx_gl, Scene(), SIZE)
    mesh = r.upload(meshes.load("builtin:car"))
    far = np.eye(4)
    far[:3, 3] = (1e5, -1e5, 1e5)
    for mode in ("vertex", "fragment"):
        near_image, far_image = r.render(mesh, mode), r.render(mesh, mode, model_matrix=far)
        assert np.isfinite(far_image).all()
        assert np.abs(near_image - far_image).max() <= 1 / 255 + 1e-6
    check_against_reference(r, mesh, model_matrix=far)


def test_two_sided_lighting_lights_back_faces(ctx_gl):
    # An open quad seen from behind: its normals point away from the eye.
    model = Model("q", (quad(np.tile([0, 0, 1.0], (4, 1))),))
    back = (View(180, 0, distance=2.0),)
    one = Renderer(ctx_gl, Scene(views=back, two_sided=False), SIZE)
    two = Renderer(ctx_gl, Scene(views=back, two_sided=True), SIZE)
    center = (SIZE[1] // 2, SIZE[0] // 2)
    for mode in ("vertex", "fragment"):
        dark = one.render(one.upload(model), mode)[center]
        lit = two.render(two.upload(model), mode)[center]
        np.testing.assert_allclose(dark, 0.0, atol=1 / 255)
        assert lit.min() > 0.5
    check_against_reference(two, two.upload(model))


def test_near_far_fit_the_model_and_coplanar_trim_does_not_fight(ctx_gl):
    # Depth resolution at the far plane with a 24-bit buffer: dz = z^2 (f - n) / (f n) / 2^24.
    for view in Scene().views:
        cam = camera_for(view, (0, 0, 0), 1.0, 16 / 9)
        dz = cam.far ** 2 * (cam.far - cam.near) / (cam.far * cam.near) / 2 ** 24
        assert dz < 1e-5, view
    # A red quad 1e-4 radii in front of a blue one: red must win on every pixel they share.
    red = quad(np.tile([0, 0, 1.0], (4, 1)), z=1e-4, material=Material("r", kd=(1, 0, 0)))
    blue = quad(np.tile([0, 0, 1.0], (4, 1)), z=0.0, material=Material("b", kd=(0, 0, 1)), size=1.0)
    big = quad(np.tile([0, 0, 1.0], (4, 1)), z=-0.99, material=Material("g", kd=(0, 0.2, 0)), size=0.001)
    model = Model("trim", (Part("r", red.positions, red.triangles, red.normals, red.material),
                           Part("b", blue.positions, blue.triangles, blue.normals, blue.material), big))
    r = Renderer(ctx_gl, Scene(views=(View(10, 5, distance=2.0),), two_sided=True), SIZE)
    image = r.render(r.upload(model), "fragment")
    covered = image.max(axis=2) > 0.2
    assert covered.mean() > 0.2
    assert (image[covered][:, 2] < 0.01).all(), "blue shows through the red trim"


def test_translucent_parts_blend_back_to_front(ctx_gl):
    # Two half-transparent quads, red in front of blue, over the background: the exact composite of
    # src*a + dst*(1-a), blue first then red.
    n = np.tile([0, 0, 1.0], (4, 1))
    red = quad(n, z=0.2, material=Material("r", kd=(1, 0, 0), opacity=0.5))
    blue = quad(n, z=-0.2, material=Material("b", kd=(0, 0, 1), opacity=0.5))
    scene = Scene(views=(View(0, 0, distance=3.0),), background=(0, 0, 0), two_sided=False)
    r = Renderer(ctx_gl, scene, SIZE)
    for order in ((red, blue), (blue, red)):
        model = Model("glass", tuple(Part(p.material.name, p.positions, p.triangles, p.normals, p.material)
                                     for p in order))
        image = r.render(r.upload(model), "fragment")
        center = image[SIZE[1] // 2, SIZE[0] // 2]
        # Light at the eye, n.l = 1 at the centre: red 1.0, blue 1.0 (no specular). blue over black: (0,0,.5);
        # red over that: (.5, 0, .25).
        np.testing.assert_allclose(center, (0.5, 0, 0.25), atol=2 / 255)


# Specialization -----------------------------------------------------------------------------------------

def test_terms_not_called_for_are_not_compiled(ctx_gl):
    r = Renderer(ctx_gl, Scene(), SIZE)
    matte = r.upload(ball(ks=(0, 0, 0)))  # no specular anywhere, Ka 0 and no ambient light
    fx = r.effects(matte)
    assert (fx.ambient, fx.diffuse, fx.specular, fx.attenuation, fx.blend) == (False, True, False, False, False)
    for mode in ("vertex", "fragment"):
        program = r.program(mode, fx)
        assert "u_kd" in program
        assert "u_ks" not in program and "u_ns" not in program and "u_ka" not in program
    full = r.program("fragment", Effects(ambient=True, diffuse=True, specular=True))
    assert "u_ks" in full and "u_ka" in full


@pytest.mark.parametrize("term, coefficients", [("ambient", (0, 1, 1)), ("diffuse", (1, 0, 1)),
                                                ("specular", (1, 1, 0))])
def test_variant_without_a_term_equals_the_full_shader_with_it_zeroed(ctx_gl, term, coefficients):
    model = ball(ka=(0.3, 0.3, 0.3))
    full = Effects(ambient=True, diffuse=True, specular=True, two_sided=True)
    zeroed = Renderer(ctx_gl, Scene(ambient=(0.4, 0.4, 0.4), coefficients=coefficients), SIZE)
    variant = Renderer(ctx_gl, Scene(ambient=(0.4, 0.4, 0.4)), SIZE)
    for mode in ("vertex", "fragment"):
        a = zeroed.render(zeroed.upload(model), mode, effects=full)
        b = variant.render(variant.upload(model), mode, effects=full.without(term))
        assert np.abs(a - b).max() <= 1 / 255 + 1e-6


def test_attenuation_is_compiled_only_when_asked(ctx_gl):
    on = Renderer(ctx_gl, Scene(attenuation=True), SIZE)
    mesh = on.upload(ball())
    assert on.effects(mesh).attenuation
    check_against_reference(on, mesh)
    assert not Renderer(ctx_gl, Scene(), SIZE).effects(mesh).attenuation


def test_two_lights(ctx_gl):
    scene = Scene(lights=(Light(), Light((5, 5, 5), color=(0.3, 0.3, 1.0), space="world")))
    r = Renderer(ctx_gl, scene, SIZE)
    mesh = r.upload(ball())
    assert r.effects(mesh).lights == 2
    check_against_reference(r, mesh)


# Programs ---------------------------------------------------------------------------------------------------

def test_defines_follow_version_and_keep_line_numbers():
    source = preprocess("fragment_lit.frag", {"HAS_DIFFUSE": 1})
    lines = source.splitlines()
    assert lines[0] == "#version 330" and lines[1] == "#define HAS_DIFFUSE 1"
    assert lines[2] == "#line 2"
    assert "float specular_power(float x, float ns) {" in lines  # lighting.glsl, included


def test_compile_error_carries_file_defines_and_numbered_source(ctx_gl):
    cache = ProgramCache(ctx_gl.ctx)
    with pytest.raises(ShaderCompileError) as err:
        cache.get("fragment_lit.vert", "fragment_lit.frag", {"HAS_DIFFUSE": 1, "NUM_LIGHTS": "two"})
    e = err.value
    assert e.file.endswith("fragment_lit.frag") and e.defines["NUM_LIGHTS"] == "two"
    # `two` is used as the array size on line 17 of lighting.glsl (u_light_position[NUM_LIGHTS]).
    assert "lighting.glsl:17:" in str(e)
    assert "   1  #version 330" in str(e)


def test_render_size_and_view_errors(ctx_gl):
    with pytest.raises(ShadingError, match="render size"):
        Renderer(ctx_gl, Scene(), (0, 10))
    r = Renderer(ctx_gl, Scene(), SIZE)
    with pytest.raises(ShadingError, match="view 7 does not exist"):
        r.render(r.upload(sphere(8)), "fragment", 7)
    with pytest.raises(ShadingError, match="unknown mode 'gouraud'"):
        r.render(r.upload(sphere(8)), "gouraud")


@pytest.mark.slow
def test_nissan_draws_at_most_one_call_per_material(ctx_gl, nissan, tmp_path):
    from tests.conftest import save_png
    r = Renderer(ctx_gl, Scene(), (320, 180))
    mesh = r.upload(nissan)
    image = r.render(mesh, "fragment")
    assert r.last_draw_calls <= len(nissan.materials) == 13
    save_png(tmp_path / "nissan.png", image)
    check_against_reference(r, mesh)


def test_an_ambient_only_program_reads_no_normal_and_gives_the_ambient_colour(ctx_gl):
    # Kd = Ks = 0: only the ambient term is compiled; the programs then have no in_normal attribute, and the
    # vertex array must not bind one. Every covered pixel is Ca * La * Ka = 1 * 0.5 * 0.4 = 0.2 exactly (51/255).
    model = ball(ka=(0.4, 0.4, 0.4), kd=(0, 0, 0), ks=(0, 0, 0))
    renderer = Renderer(ctx_gl, Scene(ambient=(0.5, 0.5, 0.5), background=(0, 0, 0)), SIZE)
    mesh = renderer.upload(model)
    assert renderer.effects(mesh).names == ("ambient", "two_sided")
    for mode in ("vertex", "fragment"):
        image = renderer.render(mesh, mode, 0)
        covered = image.max(axis=2) > 0
        assert covered.sum() > 1000 and np.all(np.round(image[covered] * 255) == 51)
    mesh.release()
    renderer.release()


@pytest.mark.parametrize("name", ["msaa4", "ssaa4", "ssaa16"])
def test_each_sampling_frees_what_it_made(ctx_gl, name):
    # moderngl keeps no count of live objects, so count the framebuffer's attachments and the resolve pass's
    # objects as the target made them, and check every one is released.
    from shading.sampling import parse_sampling
    renderer = Renderer(ctx_gl, Scene(), SIZE, parse_sampling(name))
    mesh = renderer.upload(ball())
    for mode in ("vertex", "fragment"):
        renderer.render(mesh, mode, 0)
    made = [obj for target in renderer._targets.values() for obj in target._objects]
    assert len(made) == 2 * (6 if name.startswith("msaa") else 7)
    mesh.release()
    renderer.release()
    assert all(getattr(obj, "mglo", None) is None or type(obj.mglo).__name__ == "InvalidObject" for obj in made)


def test_part_ids_give_each_part_exactly_its_pixels(ctx_gl):
    # Two quads side by side, one red and one green (diffuse only, light at the eye): the id pass must name the
    # part of every pixel the picture shows in that part's colour, and -1 on the background.
    up = np.tile([0.0, 0.0, 1.0], (4, 1))
    red = Material("red", kd=(1.0, 0.0, 0.0))
    green = Material("green", kd=(0.0, 1.0, 0.0))
    left = quad(up, material=red)
    right = Part("right", left.positions + [2.2, 0, 0], left.triangles, up, green)
    model = Model("pair", (Part("left", left.positions, left.triangles, up, red), right))
    renderer = Renderer(ctx_gl, Scene(views=(View(0.0, 0.0),), background=(0, 0, 0), two_sided=False), SIZE)
    mesh = renderer.upload(model)
    image = renderer.render(mesh, "fragment", 0)
    ids = renderer.part_ids(mesh, 0)
    assert set(np.unique(ids)) == {-1, 0, 1}
    assert np.array_equal(ids == 0, (image[..., 0] > 0) & (image[..., 1] == 0))
    assert np.array_equal(ids == 1, (image[..., 1] > 0) & (image[..., 0] == 0))
    mesh.release()
    renderer.release()


def test_a_new_mesh_never_reuses_a_released_meshs_camera(ctx_gl):
    # A released GPUMesh's id() often comes back for the next one; the per-mesh frame set-up must not (a stale
    # camera framed the previous model: a flaky SSIM 0.93 where 1.0 was right). Ids of freed meshes are recorded
    # to show the test meets the case it is about.
    def moved():
        p = ball().parts[0]
        return Model("moved", (Part("moved", p.positions * 0.25 + [0.5, 0, 0], p.triangles, p.normals, p.material),))
    fresh = Renderer(ctx_gl, Scene(), SIZE)
    mesh = fresh.upload(moved())
    expected = fresh.render(mesh, "fragment", 0)
    mesh.release()
    fresh.release()
    renderer = Renderer(ctx_gl, Scene(), SIZE)
    ids, reused = set(), 0
    for _ in range(12):
        for model in (ball(), moved()):
            mesh = renderer.upload(model)
            reused += id(mesh) in ids
            ids.add(id(mesh))
            image = renderer.render(mesh, "fragment", 0)
            mesh.release()
            del mesh
        assert np.array_equal(image, expected)
    renderer.release()
    assert reused > 0


def test_the_calibration_draw_frees_what_it_made(ctx_gl):
    from shading.calibration import Calibration
    calibration = Calibration(ctx_gl, (64, 32))
    calibration.frame()
    assert calibration.read().max() > 0.5  # the sphere is drawn
    made = [calibration._vao, calibration._vbo, calibration._ibo, calibration.program, calibration.fbo,
            calibration._color, calibration._depth]
    calibration.release()
    assert all(type(obj.mglo).__name__ == "InvalidObject" for obj in made)


def test_a_timed_frame_does_no_set_up_work(ctx_gl, monkeypatch):
    # The sweep's timed callable (bench.sweep.timed_frame of a Renderer.prepare) is prepared before the clock: drawing it must not work out
    # effects, matrices or programs again, nor make any GL object. Every such entry point is replaced by a
    # counting fake after preparation; 20 timed frames of each mode must call none, and still draw the picture an
    # unprepared draw gives (the car has translucent glass, so the sorted path is drawn too).
    from bench.sweep import timed_frame
    from shading import renderer as renderer_module
    car = meshes.load("builtin:car")
    r = Renderer(ctx_gl, Scene(), SIZE)
    mesh = r.upload(car)
    assert any(g.material.opacity < 1 for g in mesh.groups)
    expected = {mode: r.render(mesh, mode, 0) for mode in ("vertex", "fragment")}
    frames = {mode: timed_frame(r, r.prepare(mesh, mode, 0)) for mode in ("vertex", "fragment")}
    calls = []

    def counting(name):
        def fake(*args, **kwargs):
            calls.append(name)
            raise AssertionError(f"{name} called inside a timed frame")
        return fake
    for name in ("effects", "setup", "program", "prepare", "timer_query"):
        monkeypatch.setattr(r, name, counting(f"Renderer.{name}"))
    monkeypatch.setattr(renderer_module, "effects_for", counting("effects_for"))
    monkeypatch.setattr(r.programs, "get", counting("ProgramCache.get"))
    monkeypatch.setattr(mesh, "vao", counting("GPUMesh.vao"))
    monkeypatch.setattr(mesh, "sorted_ibo", counting("GPUMesh.sorted_ibo"))
    for name in ("buffer", "vertex_array", "program", "framebuffer", "renderbuffer", "texture", "query"):
        monkeypatch.setattr(ctx_gl.ctx, name, counting(f"ctx.{name}"))
    for _ in range(20):
        for run in frames.values():
            run()
    assert calls == []
    for mode in ("vertex", "fragment"):
        np.testing.assert_array_equal(r.read(mode), expected[mode])
    monkeypatch.undo()
    mesh.release()
    r.release()
