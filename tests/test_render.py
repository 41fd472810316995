"""Rendering: exact z-depth, shading, the depth noise model, sequence folders, reruns, failures (real poses onto
real depth: tests/test_fusion.py, on a mesh fused without the frames it is compared at)."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers.render import HI, LO, K, box_room, render_scene, tree_bytes, write_scene

from synthloc import config as slconfig
from synthloc import render
from synthloc.geometry import Intrinsics, camera_rays, look_at, read_camera_yaml
from synthloc.io import tum_folder
from synthloc.io.images import read_depth_png, read_rgb, write_depth_png
from synthloc.utils import SynthlocError


def analytic_box_depth(T, K, lo=LO, hi=HI):
    """z-depth of the inside of an axis-aligned box seen from T (slab exit distances; rays have z = 1)."""
    d = camera_rays(K).reshape(-1, 3) @ T[:3, :3].T
    o = T[:3, 3]
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (hi - o) / d, np.where(d < 0, (lo - o) / d, np.inf))
    return t.min(axis=1).reshape(K.height, K.width)


POSES = np.concatenate(
    [
        look_at(
            np.array([[0.0, 0.0, 1.2], [0.5, -0.3, 1.6], [-1.0, 0.8, 0.7]]),
            np.array([[1.0, 0.0, 1.2], [-1.0, 1.0, 0.3], [1.5, -0.5, 2.0]]),
        ),
    ]
)


def test_box_room_depth_is_exact_up_to_quantisation(tmp_path):
    V, F, C = box_room()
    r = render.Renderer(V, F, K, C, colour=False)
    roll = np.eye(4)
    a = np.radians(25)
    roll[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    for T in list(POSES) + [POSES[1] @ roll]:
        z = r.depth(T)
        ref = analytic_box_depth(T, K)
        assert np.all(z > 0), "no ray may escape a closed room"
        assert np.abs(z - ref).max() < 2e-6 * ref.max()
        write_depth_png(tmp_path / "d.png", z)
        stored = read_depth_png(tmp_path / "d.png").astype(np.float64) / 5000.0
        assert np.abs(stored - ref).max() <= 0.5 / 5000 + 1e-5
        assert np.array_equal(r.depth(T, threads=3), z)  # chunked over threads: same result


def test_embree_barycentrics_reproduce_hit_points():
    V, F, C = box_room()
    r = render.Renderer(V, F, K, C)
    T = POSES[1]
    h = r.cast(T)
    tri = r.vertices[r.faces[h.prim]]
    p = (1 - h.u - h.v)[:, None] * tri[:, 0] + h.u[:, None] * tri[:, 1] + h.v[:, None] * tri[:, 2]
    ray_p = T[:3, 3] + h.dirs * h.depth[:, None]
    assert np.abs(p - ray_p).max() < 1e-4


def test_irradiance_grid_interpolates_linearly_between_its_nodes():
    V, F, C = box_room()
    r = render.Renderer(V, F, K, C, np.array([[0.0, 0.0, 2.0]]), render.defaults(lights={"max_edge": 0.4}).lights)
    g = r.grid
    assert g.n.max() > 4 and g.n.min() >= 1
    # a field linear in each face's barycentrics, different per face and side
    vals = np.zeros((2, g.total), dtype=np.float32)
    for f, m in enumerate(g.n[: len(F)]):
        i, j = (x.ravel() for x in np.meshgrid(np.arange(m + 1), np.arange(m + 1), indexing="ij"))
        keep = i + j <= m
        for side in (0, 1):
            vals[side, g.offset[f] : g.offset[f] + keep.sum()] = 10 * side + f % 7 + 3 * i[keep] / m + 5 * j[keep] / m
    g.values = vals
    rng = np.random.default_rng(0)
    f = rng.integers(0, len(F), 20000)
    u, v = rng.random(20000).astype(np.float32), rng.random(20000).astype(np.float32)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    back = rng.random(len(F)) < 0.5
    got = g.interpolate(f, u, v, back)
    expect = 10 * back[f] + f % 7 + 3 * u + 5 * v
    assert np.abs(got - expect).max() < 1e-4


def test_lit_face_is_brighter_and_dim_is_darker_and_noisier():
    V, F, C = box_room()
    light = np.array([[1.5, 0.0, 1.25]])  # close to the +x wall
    r = render.Renderer(V, F, K, C, light, render.defaults(lights={"shadows": False}).lights)
    on = render.defaults().levels["on"]
    dim = render.defaults(lighting_dim={"auto_exposure": {"enabled": False}}).levels["dim"]  # the plain dim camera
    near = look_at(np.array([0.0, 0.0, 1.25]), np.array([1.0, 0.0, 1.25]))[0]  # faces the lit wall
    far = look_at(np.array([0.0, 0.0, 1.25]), np.array([-1.0, 0.0, 1.25]))[0]  # faces the far wall
    h_near, h_far = r.cast(near), r.cast(far)
    rgb_near = r.rgb(h_near, on, np.random.default_rng(0)).astype(float)
    rgb_far = r.rgb(h_far, on, np.random.default_rng(0)).astype(float)
    assert rgb_near.shape == (K.height, K.width, 3)
    # Lambert at the image centres (walls at 0.5 m and 3.5 m from the light, normal incidence)
    s = render.defaults().lights
    albedo = (np.array([200, 180, 160]) / 255.0) ** s.gamma
    for img, d in ((rgb_near, 0.5), (rgb_far, 3.5)):
        E = s.power / (1 + (d / s.falloff) ** 2)
        expect = 255 * (albedo * (on.ambient + E)) ** (1 / s.gamma)
        got = img[K.height // 2 - 1 : K.height // 2 + 1, K.width // 2 - 1 : K.width // 2 + 1].mean(axis=(0, 1))
        assert np.abs(got - expect).max() < 3, (d, got, expect)
    assert rgb_near[K.height // 2, K.width // 2].mean() > rgb_far[K.height // 2, K.width // 2].mean() + 40
    # the lit wall darkens away from the point nearest the light
    assert rgb_near[K.height // 2, K.width // 2].mean() > rgb_near[2, 2].mean() + 40
    d1 = r.rgb(h_near, dim, np.random.default_rng(1)).astype(float)
    d2 = r.rgb(h_near, dim, np.random.default_rng(2)).astype(float)
    assert d1.mean() < 0.35 * rgb_near.mean()
    assert d1.mean() < 60
    assert (d1 - d2).std() > 2.0  # noisy, seeded per frame
    assert np.array_equal(r.rgb(h_near, dim, np.random.default_rng(1)), d1.astype(np.uint8))
    on_again = r.rgb(h_near, on, np.random.default_rng(5)).astype(float)
    assert (rgb_near - on_again).std() < (d1 - d2).std()


def test_cast_shadows_darken_the_floor_behind_a_block():
    import trimesh

    V, F, C = box_room()
    block = trimesh.creation.box(extents=(0.6, 0.6, 1.0))
    block.apply_translation((0.0, 0.0, 0.5))
    V2 = np.concatenate([V, block.vertices])
    F2 = np.concatenate([F, block.faces + len(V)])
    C2 = np.concatenate([C, np.tile((90, 90, 200), (len(block.faces), 1))]).astype(np.uint8)
    light = np.array([[-1.2, 0.0, 2.2]])
    cam = look_at(np.array([0.0, 0.0, 2.4]) + [0, -0.01, 0], np.array([0.0, 0.0, 0.0]), up=np.array([1.0, 0, 0]))[0]
    lit = render.Renderer(V2, F2, K, C2, light, render.defaults(lights={"shadows": False}).lights)
    sh = render.Renderer(V2, F2, K, C2, light, render.defaults(lights={"shadows": True}).lights)
    on = render.defaults().levels["on"]
    rng = np.random.default_rng(0)
    a = lit.rgb(lit.cast(cam), on, rng).astype(float).mean(axis=2)
    b = sh.rgb(sh.cast(cam), on, rng).astype(float).mean(axis=2)
    assert np.array_equal(lit.depth(cam), sh.depth(cam))  # shading never changes depth
    assert (b < a - 5).mean() > 0.03  # some floor falls into shadow
    assert (b > a + 1).mean() == 0.0  # nothing gets brighter


def test_noise_sigma_follows_nguyen():
    # the schema's defaults (lateral noise, shadow and speckle holes included) on a planted fronto-parallel plane:
    # the axial std of the returns matches the model at that depth, the lateral shift leaves a plane as it is
    noise = render.defaults(noise={"enabled": True, "subpixel": 0, "edge_dropout": 0.0, "max_depth": 20.0}).noise
    assert noise.lateral and noise.shadow and noise.speckle > 0
    rng = np.random.default_rng(3)
    for z in (1.0, 2.0, 3.5):
        clean = np.full((200, 200), z)
        noisy = render.kinect_noise(clean, np.zeros(clean.size), Intrinsics(200, 200, 100, 100, 99.5, 99.5), noise, rng)
        ok = noisy > 0
        assert 0.95 < ok.mean() < 0.995  # speckle holes only: about 1 - (1 - 0.001)^9 of the pixels
        sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
        assert np.std(noisy[ok] - z) == pytest.approx(sigma, rel=0.05)
        assert abs(np.mean(noisy[ok] - z)) < 3 * sigma / 190
    assert noise.sigma(2.0, np.radians(70)) > noise.sigma(2.0, 0.0)


def _only(**kw):
    """A noise model with every effect off except those given (axial, quantisation, holes, lateral, ...)."""
    off = dict(sigma_a=0.0, sigma_b=0.0, sigma_angular=0.0, subpixel=0, edge_dropout=0.0, lateral_sigma=0.0)
    off.update(lateral_angular=0.0, shadow=False, speckle=0.0, dropout=0.0, grazing_angle=90.0, max_depth=20.0)
    return render.defaults(noise={"enabled": True, **off, **kw}).noise


def test_old_noise_blocks_draw_and_return_what_they_did():
    # a DepthNoise built without the newer fields (as a PoseNet or older block would) keeps them off
    from synthloc.depth_noise import DepthNoise

    d = render.defaults(noise={"enabled": True}).noise
    old = {k: getattr(d, k) for k in list(DepthNoise.__dataclass_fields__)[:13]}
    n = DepthNoise(**old)
    assert not n.lateral and not n.shadow and n.speckle == 0
    z = np.full((30, 40), 2.0)
    z[:, 20:] = 3.0
    out = render.kinect_noise(z, np.zeros(z.size), K, n, np.random.default_rng(1))
    g = np.random.default_rng(1)
    ref = z + n.sigma(z) * g.standard_normal(z.shape)  # the first draw is the axial noise, as before
    fb = K.fx * n.baseline
    ref = fb / (np.maximum(np.rint(fb / ref * n.subpixel), 1.0) / n.subpixel)
    far = (out > 0) & (np.abs(np.arange(40) - 19.5) > 4)[None, :]
    np.testing.assert_allclose(out[far], ref[far].astype(np.float32))


def test_lateral_noise_jitters_edges_as_the_model_says():
    # sigma_L = 0.8 px at theta = 0: a pixel reads across a vertical edge k px away when round(0.8 g) >= k
    from scipy.stats import norm

    z = np.full((4000, 20), 2.0)
    z[:, 10:] = 3.0
    out = render.kinect_noise(z, np.zeros(z.size), K, _only(lateral_sigma=0.8), np.random.default_rng(2))
    changed = (out != z).mean(axis=0)
    p1, p2 = norm.sf(0.5 / 0.8), norm.sf(1.5 / 0.8)  # P(round(0.8 g) >= 1), >= 2
    assert changed[9] == pytest.approx(p1, abs=0.02) and changed[10] == pytest.approx(p1, abs=0.02)
    assert changed[8] == pytest.approx(p2, abs=0.01) and changed[11] == pytest.approx(p2, abs=0.01)
    assert changed[:5].max() == 0 and changed[15:].max() == 0  # nothing moves on the flat parts
    assert set(np.unique(out)) == {2.0, 3.0}  # nearest pixel: no depth mixes the two sides
    assert _only().sigma_lateral(np.radians(60)) == pytest.approx(0.0)
    assert render.defaults().noise.sigma_lateral(np.radians(60)) == pytest.approx(0.8 + 0.035 * 2.0)


def test_projector_shadow_is_a_band_left_of_a_foreground_box():
    # projector 7.5 cm right of the camera: a box at 1 m before a wall at 2.5 m hides from the projector the wall
    # columns u with u - fb / 2.5 > a - fb / 1.0 (a = the box's left column), i.e. 23 columns at fx = 525
    Kq = Intrinsics(120, 20, 525, 525, 59.5, 9.5)
    z = np.full((20, 120), 2.5)
    z[:, 50:80] = 1.0
    out = render.kinect_noise(z, np.zeros(z.size), Kq, _only(shadow=True), np.random.default_rng(0))
    holes = out == 0
    fb = 525 * 0.075
    expect = (np.arange(120) < 50) & (np.arange(120) - fb / 2.5 > 50 - fb / 1.0)
    assert expect.sum() == 23
    assert np.array_equal(holes, np.broadcast_to(expect, holes.shape))  # nothing right of the box, nothing on it


def test_holes_at_a_planted_depth_edge_and_speckle_blobs():
    z = np.full((400, 60), 2.0)
    z[:, 30:] = 3.0
    out = render.kinect_noise(z, np.zeros(z.size), K, _only(edge_dropout=0.8), np.random.default_rng(4))
    share = (out == 0).mean(axis=0)
    # the two columns at the jump, dilated by one: columns 28-31 lose 80 % of their pixels, no other column any
    assert np.allclose(share[28:32], 0.8, atol=0.05) and share[:28].max() == 0 and share[32:].max() == 0
    flat = np.full((500, 500), 2.0)
    out = render.kinect_noise(flat, np.zeros(flat.size), K, _only(speckle=0.002), np.random.default_rng(5))
    assert (out == 0).mean() == pytest.approx(1 - (1 - 0.002) ** 9, rel=0.1)  # 3 x 3 blobs (radius 1)
    assert np.array_equal(
        out, render.kinect_noise(flat, np.zeros(flat.size), K, _only(speckle=0.002), np.random.default_rng(5))
    )


def test_noise_dropouts_and_quantisation():
    # the lateral shift off: a grazing row would otherwise read the angles of the rows next to it
    noise = render.defaults(noise={"enabled": True, "lateral_sigma": 0.0, "lateral_angular": 0.0}).noise
    Kq = Intrinsics(100, 50, 525, 525, 49.5, 24.5)
    z = np.full((50, 100), 2.0)
    z[:, 50:] = 3.0  # a depth edge
    theta = np.zeros(z.size)
    theta[:100] = np.radians(85)  # first row seen at grazing angle
    out = render.kinect_noise(z, theta, Kq, noise, np.random.default_rng(0))
    assert np.all(out[0] == 0)
    assert (out[:, 48:52] == 0).mean() > 0.5  # edge pixels mostly dropped
    vals = out[5:, :40][out[5:, :40] > 0]
    disp = 525 * 0.075 / vals * 8
    assert np.allclose(disp, np.rint(disp), atol=1e-3)  # 1/8 px disparity steps
    assert np.std(vals - 2.0) > 0.004


def test_render_sequence_writes_a_tum_folder_byte_identically(tmp_path):
    T = write_scene(tmp_path)
    out = render_scene(tmp_path, tmp_path / "r1" / "on")
    names = {p.name for p in out.iterdir()}
    assert {
        "depth",
        "rgb",
        "rgb.txt",
        "depth.txt",
        "groundtruth.txt",
        "associations.txt",
        "camera.yaml",
        "gravity.txt",
    } <= names
    assert "depth_gt" not in names
    Kr, scale = read_camera_yaml(out / "camera.yaml")
    assert Kr == K and scale == 5000.0
    seq = tum_folder.read_sequence(out)
    assert len(seq) == 5 and seq.dropped == 0
    assert np.allclose(seq.poses, T, atol=1e-8)
    assert np.allclose(seq.gravity, [0, 0, -1])
    assert Path(seq.depth_paths[1]).name == "0.333333.png"
    raw = read_depth_png(seq.depth_paths[2])
    assert raw.dtype == np.uint16
    ref = analytic_box_depth(T[2], K)
    assert np.abs(seq.depth(2) - ref).max() <= 0.5 / 5000 + 1e-5
    assert read_rgb(seq.rgb_paths[0]).shape == (K.height, K.width, 3)
    again = render_scene(tmp_path, tmp_path / "r2" / "on", threads=3)
    assert tree_bytes(out) == tree_bytes(again)


def test_depth_is_independent_of_lighting_and_noise_keeps_clean_depth(tmp_path):
    write_scene(tmp_path, with_lights=True)
    cfg = {"noise": {"enabled": True}}
    on = render_scene(tmp_path, tmp_path / "on", config=cfg)
    dim = render_scene(tmp_path, tmp_path / "dim", lighting="dim", config=cfg)
    clean = render_scene(tmp_path, tmp_path / "clean")
    for name in sorted(p.name for p in (on / "depth").iterdir()):
        assert (on / "depth" / name).read_bytes() == (dim / "depth" / name).read_bytes()
        assert (on / "depth_gt" / name).read_bytes() == (clean / "depth" / name).read_bytes()
        assert (on / "depth" / name).read_bytes() != (clean / "depth" / name).read_bytes()
        night, day = (read_rgb(d / "rgb" / name).astype(float) for d in (dim, on))
        # the night camera's auto-exposure: about as bright as by day, but grainy (neighbour differences)
        assert np.diff(night, axis=1).std() > 2 * np.diff(day, axis=1).std()
    again = render_scene(tmp_path, tmp_path / "again", config=cfg, threads=3)  # noise seeded per frame: same bytes
    assert tree_bytes(again) == tree_bytes(on)
    gt = tum_folder.read_sequence(on, depth_dir="depth_gt")
    noisy = tum_folder.read_sequence(on)
    d_gt, d_noisy = gt.depth(0), noisy.depth(0)
    both = (d_gt > 0) & (d_noisy > 0)
    assert 0.001 < np.abs(d_gt - d_noisy)[both].mean() < 0.05


def test_a_failed_render_leaves_nothing(tmp_path, monkeypatch):
    write_scene(tmp_path)
    calls = {"n": 0}
    real = render.Renderer.rgb

    def failing(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("killed")
        return real(self, *a, **k)

    monkeypatch.setattr(render.Renderer, "rgb", failing)
    with pytest.raises(RuntimeError):
        render_scene(tmp_path, tmp_path / "out" / "on")
    assert not (tmp_path / "out" / "on").exists()
    assert list((tmp_path / "out").iterdir()) == []


def test_errors_are_clear(tmp_path):
    write_scene(tmp_path)
    with pytest.raises(SynthlocError, match="lighting"):
        render_scene(tmp_path, tmp_path / "x", lighting="sunset")
    with pytest.raises(SynthlocError, match="not found"):
        render.render_sequence(tmp_path / "nope.ply", tmp_path / "groundtruth.txt", tmp_path / "y", camera=K.to_dict())
    (tmp_path / "bad.txt").write_text("0 1 2 3\n")
    with pytest.raises(SynthlocError, match=r"bad\.txt:1"):
        render.render_sequence(tmp_path / "mesh.ply", tmp_path / "bad.txt", tmp_path / "z", camera=K.to_dict())
    with pytest.raises(SynthlocError, match=r"render\.noise: .*'sigma'"):
        render.RenderConfig.from_dict({"noise": {"sigma": 1}})


def test_night_camera_auto_exposure_is_brighter_than_plain_dim_and_noisier_than_lit():
    """A planted grey card: flat radiance m = 0.002 at night (about the living room's), 0.2 lit. The auto-exposure
    needs k = 0.18 / 0.002 = 90, takes the longest exposure (4) and the largest gain (16): the frame is 64 x the
    scene, brighter than the plain dim camera's 1.5 x, with 32 electrons a pixel: far noisier than the lit frame's
    800 (same sensor, noise on in both)."""
    V, F, C = box_room()
    r = render.Renderer(V, F, K, C, None, render.defaults(lights={"shadows": False}).lights)
    n = K.width * K.height
    night, lit = np.full((3, n), 0.002, np.float32), np.full((3, n), 0.2, np.float32)
    ae = render.defaults().levels["dim"]
    plain = render.defaults(lighting_dim={"auto_exposure": {"enabled": False}}).levels["dim"]
    on_noisy = render.defaults(lighting_on={"noise": True}).levels["on"]
    assert ae.exposure(night) == pytest.approx((4.0, 16.0))
    assert ae.auto_exposure.settings(np.full(4, 0.1)) == pytest.approx((1.8, 1.0))  # exposure first, no gain
    assert ae.auto_exposure.settings(np.full(4, 0.0005)) == pytest.approx((4.0, 16.0))  # capped: below target
    assert plain.exposure(night) is None
    img_ae = r.sensor(night.copy(), ae, np.random.default_rng(0)).astype(float)
    img_plain = r.sensor(night.copy(), plain, np.random.default_rng(0)).astype(float)
    img_lit = r.sensor(lit.copy(), on_noisy, np.random.default_rng(0)).astype(float)
    gamma = render.defaults().lights.gamma
    quiet = render.defaults(lighting_dim={"noise": False}).levels["dim"]
    exact = r.sensor(night.copy(), quiet, np.random.default_rng(0)).astype(float)
    assert exact.mean() == pytest.approx(255 * (0.002 * 64) ** (1 / gamma), abs=1.0)  # 64 x the scene
    assert img_plain.mean() == pytest.approx(255 * (0.002 * 1.5) ** (1 / gamma), abs=3.0)
    assert img_ae.mean() > 4 * img_plain.mean()  # brighter than the plain dim frame
    assert img_ae.std() > 3 * img_lit.std() and img_lit.std() > 0.5  # noisier than the (noisy) lit frame
    assert img_ae.std() / img_ae.mean() > 3 * img_lit.std() / img_lit.mean()  # also relative to its level


def test_render_settings_come_from_the_schema():
    """No second default in code: an empty block is the schema's, and the default config changes none of it."""
    cfg = slconfig.load(Path(__file__).resolve().parents[1] / "config" / "config.yaml")
    assert render.RenderConfig.from_dict(cfg["render"]) == render.defaults()
    schema = slconfig.block_schema("render")["properties"]
    assert render.defaults().noise.sigma_b == schema["noise"]["properties"]["sigma_b"]["default"]
    assert render.defaults().levels["dim"].gain == schema["lighting_dim"]["properties"]["gain"]["default"]
    assert render.defaults(lighting_dim={"gain": 4.0}).levels["dim"].lamps == render.defaults().levels["dim"].lamps
    with pytest.raises(SynthlocError, match=r"render\.noise\.dropout"):
        render.defaults(noise={"dropout": "often"})


def test_room_lights_cover_the_room():
    L = render.room_lights([0, 0, 0], [5.0, 2.0, 2.6], spacing=2.5, below_ceiling=0.3)
    assert L.shape == (2, 3)
    assert np.allclose(L[:, 2], 2.3) and np.allclose(L[:, 0], [1.25, 3.75]) and np.allclose(L[:, 1], 1.0)


def test_the_plan_switches_depth_noise_on_by_role():
    from synthloc.plan import Plan

    root = Path(__file__).resolve().parents[1]
    cfg = slconfig.validate(yaml.safe_load((root / "config" / "smoke.yaml").read_text()))
    plan = Plan(cfg, root)
    # defaults: Siamese training/validation, calibration/evaluation and PoseNet (posenet.noise) renders noisy
    assert [plan.depth_noise("smoke_room", f"t0{k}") for k in range(6)] == [True] * 6
    p = plan.render_settings("smoke_room", "t00", "on")
    assert p["noise"]["enabled"] and set(p) == {"noise", "lights", "sensor", "background", "lighting_on"}
    assert {k: v for k, v in p["noise"].items() if k != "enabled"} == {
        k: v for k, v in cfg["render"]["noise"].items() if k != "enabled"
    }
    cfg["posenet"]["noise"] = False
    assert not Plan(cfg, root).render_settings("smoke_room", "t05", "dim")["noise"]["enabled"]
    cfg["siamese"]["train_noise"] = False
    want = [False] * 2 + [True] * 2 + [False] * 2
    assert [Plan(cfg, root).depth_noise("smoke_room", f"t0{k}") for k in range(6)] == want
    cfg["eval"]["depth_noise"] = False
    assert not any(Plan(cfg, root).depth_noise("smoke_room", f"t0{k}") for k in range(6))
    cfg["render"]["noise"]["enabled"] = True  # every render but PoseNet's, which posenet.noise decides
    assert [Plan(cfg, root).depth_noise("smoke_room", f"t0{k}") for k in range(6)] == [True] * 4 + [False] * 2


def test_overlap_of_a_noisy_render_is_the_clean_renders(tmp_path):
    # the ground truth never sees the noise: overlap reads depth_gt/ where a render has it
    from synthloc import overlap

    write_scene(tmp_path)
    noisy = render_scene(tmp_path, tmp_path / "noisy", config={"noise": {"enabled": True}})
    clean = render_scene(tmp_path, tmp_path / "clean")
    a = overlap.sequence_overlap(overlap.read_for_overlap(noisy), stride=2, max_depth=8.0)
    b = overlap.sequence_overlap(overlap.read_for_overlap(clean), stride=2, max_depth=8.0)
    np.testing.assert_array_equal(a, b)
    c = overlap.sequence_overlap(tum_folder.read_sequence(noisy), stride=2, max_depth=8.0)  # the noisy depth/
    assert not np.array_equal(a, c)
