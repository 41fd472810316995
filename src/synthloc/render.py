"""Render TUM RGB-D sequences of a scene mesh along a trajectory: Embree ray casting, Lambertian room lights.

Depth is exact z-depth from one Embree ray per pixel (`embreex`, camera-frame directions with z = 1 so that the
hit distance `tfar` *is* z-depth). Colour is Lambertian: linear albedo (the mesh's per-face sRGB colours) times
(ambient + irradiance from a few point lights near the ceiling), with soft cast shadows. Because a diffuse
surface looks the same from every view, irradiance is computed once per scene, on a barycentric grid over each
face (both sides, shadow rays included; `IrradianceGrid`), and interpolated per pixel with Embree's
barycentrics. A sensor model (shot + read noise, gain, gamma) turns radiance into 8-bit RGB; the `dim` lighting
(night) is the same scene with the lamps nearly off and little ambient light, taken by a camera with auto-exposure
(`AutoExposure`): like a real camera at night it lengthens its exposure up to the frame time and raises its gain up
to the sensor's limit to reach a mid-grey mean level, so the frame comes out brighter, with the shot noise of the
few electrons collected and the read noise amplified by the gain (without auto-exposure: dark and noisy).
Depth never depends on the lighting. Optional Kinect-like depth noise (Nguyen et al. 2012, `depth_noise`) is
applied to a copy; the clean depth is then written to `depth_gt/`.

Every random draw is seeded per frame from the config seed and stable names, so reruns are byte-identical, and
frames are rendered in a thread pool (Embree releases the GIL while it traces).
"""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from . import interrupt
from . import schema as slschema
from .depth_noise import DepthNoise, kinect_noise
from .geometry import TUM_DEPTH_SCALE, Intrinsics, camera_rays, write_camera_yaml
from .irradiance import IrradianceGrid
from .utils import SynthlocError, atomic_dir, progress, stable_seed

log = logging.getLogger(__name__)

DEPTH_SCALE = TUM_DEPTH_SCALE  # renders are TUM folders


# -- parameters: the `render` config block; every default is the schema's (config.complete fills them in) --------
def _from_dict(cls, d: dict):
    names = {f.name for f in fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise SynthlocError(f"config key render: unknown {cls.__name__} keys {sorted(unknown)}")
    return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


@dataclass(frozen=True)
class AutoExposure:
    """A camera's auto-exposure (`render.lighting_dim.auto_exposure`): exposure first, then gain, to a target level.

    Per frame the meter reads the mean linear level m of the scene at the base exposure (the lit camera's); the
    camera needs a factor k = target / m. It lengthens the exposure to e = min(k, max_exposure) (more light, so
    more electrons: shot noise grows only as the square root) and makes up the rest with gain g = clip(k / e, 1,
    max_gain) (which multiplies signal, shot and read noise alike). A frame darker than the limits allow stays
    darker than the target. Assumptions, chosen a priori (config/README.md): the meter is the whole-frame mean of
    the frame itself (a converged auto-exposure, no lag or flicker), the target is mid-grey (18 % linear), the
    base exposure is a quarter of the longest (1/120 s lit against 1/30 s, the frame time of a 30 Hz camera), and
    the sensor's largest gain is 16 (24 dB).
    """

    enabled: bool
    target: float
    max_exposure: float
    max_gain: float

    def settings(self, radiance: np.ndarray) -> tuple[float, float]:
        """(exposure, gain) for a frame of linear radiance (any shape; 1 = saturation at the base exposure)."""
        m = float(np.clip(radiance, 0.0, 1.0).mean())
        k = self.target / max(m, 1e-12)
        e = min(k, self.max_exposure)
        return e, min(max(k / e, 1.0), self.max_gain)


@dataclass(frozen=True)
class LightLevel:
    """One lighting condition: lamp scale, ambient light, sky seen through openings, camera gain, sensor noise, and
    the camera's auto-exposure (None or disabled: base exposure and the fixed `gain`)."""

    lamps: float
    ambient: float
    sky: float
    gain: float
    noise: bool
    auto_exposure: AutoExposure | None = None

    @classmethod
    def from_dict(cls, d: dict) -> LightLevel:
        d = dict(d)
        ae = d.pop("auto_exposure", None)
        return cls(**d, auto_exposure=None if ae is None else AutoExposure(**ae))

    def exposure(self, radiance: np.ndarray) -> tuple[float, float] | None:
        """(exposure, gain) the auto-exposure picks for this frame, or None when there is none."""
        if self.auto_exposure is None or not self.auto_exposure.enabled:
            return None
        return self.auto_exposure.settings(radiance)


LIGHTINGS = ("on", "dim")


@dataclass(frozen=True)
class Shading:
    """Room lights (`render.lights`), the camera's sensor (`render.sensor`) and the background colour."""

    light_spacing: float  # one ceiling light per this many metres of room (x and y)
    below_ceiling: float  # lights hang this far below the top of the scene bounds
    power: float  # irradiance of one light at normal incidence, close by
    falloff: float  # E ~ power cos / (1 + (d / falloff)^2)
    shadows: bool  # cast shadows (shadow rays from face corners, once per scene)
    max_edge: float  # irradiance grid spacing on large faces (m; 0 = corners only)
    full_well: float  # electrons at saturation (shot noise ~ sqrt(electrons))
    read_noise: float  # electrons
    background: tuple  # sRGB colour seen through openings, times the level's `sky`
    gamma: float


@dataclass(frozen=True)
class RenderConfig:
    """The `render` block of the config: noise, lights + sensor + background, lighting_on / lighting_dim.

    (`lightings`, the list of lightings to render, is the workflow's business and ignored here.)
    """

    noise: DepthNoise
    lights: Shading
    levels: dict

    @classmethod
    def from_dict(cls, d: dict | None) -> RenderConfig:
        """From a (possibly partial) `render` block; what it leaves out takes the schema's default."""
        d = slschema.complete(d, "render")
        levels = {name: LightLevel.from_dict(d[f"lighting_{name}"]) for name in LIGHTINGS}
        shading = {**d["lights"], **d["sensor"], "background": d["background"]}
        return cls(noise=_from_dict(DepthNoise, d["noise"]), lights=_from_dict(Shading, shading), levels=levels)


def defaults(**blocks) -> RenderConfig:
    """The schema's render settings, with `blocks` (e.g. noise={"enabled": True}) overriding them."""
    return RenderConfig.from_dict(blocks)


# -- lights ----------------------------------------------------------------------------------------------------
def room_lights(lo: np.ndarray, hi: np.ndarray, spacing: float, below_ceiling: float) -> np.ndarray:
    """Ceiling lights on a regular grid over the scene bounds (z up): one per `spacing` m along x and y."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    size = hi - lo
    nx, ny = (max(1, int(round(s / spacing))) for s in size[:2])
    xs = lo[0] + (np.arange(nx) + 0.5) * size[0] / nx
    ys = lo[1] + (np.arange(ny) + 0.5) * size[1] / ny
    z = hi[2] - min(below_ceiling, 0.25 * size[2])
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)


def scene_lights(scene_info: dict | None, mesh_bounds: np.ndarray, shading: Shading) -> np.ndarray:
    """Light positions: `lights` of scene.yaml when it lists them, else a grid from its bounds (or the mesh's)."""
    info = scene_info or {}
    if info.get("lights"):
        L = np.asarray(info["lights"], dtype=np.float64)
        if L.ndim != 2 or L.shape[1] != 3 or not np.all(np.isfinite(L)):
            raise SynthlocError("scene.yaml: 'lights' must be a list of [x, y, z] positions")
        return L
    lo, hi = _bounds(info.get("bounds"), mesh_bounds)
    return room_lights(lo, hi, shading.light_spacing, shading.below_ceiling)


def _bounds(b, mesh_bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds from scene.yaml ({min, max} or [[min], [max]]), falling back to the mesh's bounds."""
    try:
        if isinstance(b, dict):
            lo, hi = np.asarray(b["min"], dtype=np.float64), np.asarray(b["max"], dtype=np.float64)
        elif b is not None:
            lo, hi = (np.asarray(x, dtype=np.float64) for x in b)
        else:
            raise KeyError
        if lo.shape == (3,) and hi.shape == (3,) and np.all(hi > lo):
            return lo, hi
    except (KeyError, TypeError, ValueError):
        pass
    return np.asarray(mesh_bounds[0], dtype=np.float64), np.asarray(mesh_bounds[1], dtype=np.float64)


# -- the renderer ----------------------------------------------------------------------------------------------
def _embree_scene(vertices: np.ndarray, faces: np.ndarray):
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, np.ascontiguousarray(vertices, dtype=np.float32), np.ascontiguousarray(faces, dtype=np.int32))
    return scene


def _unit_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(norm > 0, n / np.where(norm > 0, norm, 1.0), 0.0)


def srgb_to_linear(c: np.ndarray, gamma: float = 2.2) -> np.ndarray:
    return (np.asarray(c, dtype=np.float64) / 255.0) ** gamma


@dataclass
class Hits:
    """One cast: per pixel (flattened) z-depth (0 = no return), primitive id (-1), barycentrics, ray dirs."""

    depth: np.ndarray
    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    dirs: np.ndarray
    centre: np.ndarray


class Renderer:
    """Ray-cast depth and shaded colour of one triangle mesh for one pinhole camera.

    Args:
        vertices, faces: the mesh (metres).
        K: the camera.
        face_colors: (F, 3) uint8 sRGB albedo per face (grey when None).
        lights: (L, 3) light positions; None or empty = ambient light only.
        shading: lights and sensor parameters.
        colour: False for a depth-only renderer (no irradiance grid).
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        K: Intrinsics,
        face_colors=None,
        lights=None,
        shading: Shading | None = None,
        colour: bool = True,
    ):
        shading = shading if shading is not None else defaults().lights
        self.shading = shading
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        if face_colors is None:
            face_colors = np.full((len(self.faces), 3), 180, dtype=np.uint8)
        self.K = K
        self.scene = _embree_scene(self.vertices, self.faces)
        self.rays = camera_rays(K).reshape(-1, 3).astype(np.float32)
        self.normals = _unit_normals(self.vertices, self.faces).astype(np.float32)
        self._plane = np.einsum("ij,ij->i", self.normals, self.vertices[self.faces[:, 0]])  # n . x on each face
        self.albedo = np.ascontiguousarray(
            srgb_to_linear(np.asarray(face_colors)[:, :3], shading.gamma).T, dtype=np.float32
        )  # planar (3, F)
        self.lights = np.zeros((0, 3)) if lights is None else np.asarray(lights, dtype=np.float64).reshape(-1, 3)
        # commit the scene now: embreex commits lazily on the first run, which threads must not race for
        self.scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))
        self.grid = IrradianceGrid(self, shading) if colour else None
        g = shading.gamma
        self._lut = np.rint(255.0 * np.linspace(0.0, 1.0, 65536) ** (1.0 / g)).astype(np.uint8)
        self._bg = srgb_to_linear(shading.background, g).astype(np.float32)

    # -- geometry ----------------------------------------------------------------------------------------------
    def cast(self, T_wc: np.ndarray, threads: int = 1) -> Hits:
        """Trace one ray per pixel from pose T_wc (camera-to-world); rays are split over `threads` threads."""
        T_wc = np.asarray(T_wc, dtype=np.float64)
        dirs = _rotate(self.rays, T_wc[:3, :3])
        orig = np.empty_like(dirs)
        orig[:] = T_wc[:3, 3].astype(np.float32)
        n = len(dirs)
        if threads <= 1:
            out = [self.scene.run(orig, dirs, output=1)]
        else:
            cuts = np.linspace(0, n, threads + 1).astype(int)
            with ThreadPoolExecutor(threads) as ex:
                out = list(
                    ex.map(
                        lambda k: self.scene.run(orig[cuts[k] : cuts[k + 1]], dirs[cuts[k] : cuts[k + 1]], output=1),
                        range(threads),
                    )
                )

        def cat(key):
            return out[0][key] if len(out) == 1 else np.concatenate([o[key] for o in out])

        prim, tfar = cat("primID"), cat("tfar")
        depth = np.where(prim >= 0, tfar, np.float32(0.0))
        return Hits(depth, prim, cat("u"), cat("v"), dirs, T_wc[:3, 3].copy())

    def depth(self, T_wc: np.ndarray, threads: int = 1) -> np.ndarray:
        """z-depth (H, W) float32 in metres, 0 = no return."""
        return self.cast(T_wc, threads).depth.reshape(self.K.height, self.K.width)

    def incidence(self, hits: Hits) -> np.ndarray:
        """Angle (radians) between each pixel's ray and the surface normal it hit (pi/2 where nothing)."""
        hit = hits.prim >= 0
        cos = np.zeros(len(hits.prim), dtype=np.float32)
        d = hits.dirs[hit]
        nd = np.abs(np.einsum("ij,ij->i", self.normals[hits.prim[hit]], d)) / np.linalg.norm(d, axis=1)
        cos[hit] = nd
        return np.arccos(np.clip(cos, 0.0, 1.0))

    # -- colour ------------------------------------------------------------------------------------------------
    def radiance(self, hits: Hits, level: LightLevel) -> np.ndarray:
        """Linear RGB radiance, planar (3, H*W) float32, under lighting `level` (before the sensor)."""
        nf = len(self.faces)
        hit = hits.prim >= 0
        f = np.where(hit, hits.prim, nf)  # face nf: "no hit", albedo = background
        # the side of a face a ray hits is the side the camera is on: decided per face, once per frame
        back = np.append(self.normals @ hits.centre.astype(np.float32) < self._plane, False)
        E = self.grid.interpolate(f, hits.u, hits.v, back)
        light = np.where(hit, np.float32(level.ambient) + np.float32(level.lamps) * E, np.float32(1.0))
        albedo = np.concatenate([self.albedo, (self._bg * np.float32(level.sky))[:, None]], axis=1)
        out = np.empty((3, len(f)), dtype=np.float32)
        for c in range(3):
            np.multiply(np.take(albedo[c], f), light, out=out[c])
        return out

    def sensor(self, radiance: np.ndarray, level: LightLevel, rng: np.random.Generator) -> np.ndarray:
        """Electrons with shot and read noise (when the level has noise), times the gain, gamma-encoded to uint8.

        Takes planar (3, H*W) radiance; returns (H, W, 3) uint8 RGB. With auto-exposure the electrons are those of
        the chosen exposure (saturating at the full well) and the gain is the chosen one (`AutoExposure`).
        """
        s = self.shading
        ae = level.exposure(radiance)
        if ae is not None:
            return self._exposed(radiance, level.noise, *ae, rng)
        x = np.clip(radiance, 0.0, 1.0)
        if level.noise:
            x *= np.float32(s.full_well)
            noise = rng.standard_normal(x.shape, dtype=np.float32)
            noise *= np.sqrt(x + np.float32(s.read_noise) ** 2)
            x += noise
            x *= np.float32(level.gain * 65535.0 / s.full_well)
        else:
            x *= np.float32(level.gain * 65535.0)
        return self._encode(x)

    def _exposed(self, radiance: np.ndarray, noise: bool, exposure: float, gain: float, rng) -> np.ndarray:
        """The sensor at a chosen exposure and gain: electrons = clip(radiance x exposure, 0, 1) x full_well, shot
        and read noise on them (when `noise`), times gain, as a fraction of the full well, gamma-encoded."""
        s = self.shading
        x = np.clip(radiance * np.float32(exposure), 0.0, 1.0)
        x *= np.float32(s.full_well)
        if noise:
            n = rng.standard_normal(x.shape, dtype=np.float32)
            n *= np.sqrt(x + np.float32(s.read_noise) ** 2)
            x += n
        x *= np.float32(gain * 65535.0 / s.full_well)
        return self._encode(x)

    def _encode(self, x: np.ndarray) -> np.ndarray:
        """Planar (3, H*W) linear values on 0..65535 -> (H, W, 3) uint8 RGB through the gamma table."""
        x += np.float32(0.5)
        idx = np.clip(x, 0.0, 65535.0, out=x).astype(np.uint16)
        return np.ascontiguousarray(self._lut[idx].T).reshape(self.K.height, self.K.width, 3)

    def rgb(self, hits: Hits, level: LightLevel, rng: np.random.Generator) -> np.ndarray:
        return self.sensor(self.radiance(hits, level), level, rng)


def _rotate(rays: np.ndarray, R: np.ndarray) -> np.ndarray:
    """rays @ R.T for (N, 3) float32 rays, as three broadcast multiply-adds (BLAS is slow for an inner size 3)."""
    R = R.astype(np.float32)
    out = rays[:, 0:1] * R[:, 0]
    out += rays[:, 1:2] * R[:, 1]
    out += rays[:, 2:3] * R[:, 2]
    return out


# -- sequences -------------------------------------------------------------------------------------------------
def load_scene_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """(vertices, faces, face colours uint8 or None, bounds (2, 3)) of a scene's `mesh.ply`."""
    from .io.mesh import load_mesh

    mesh = load_mesh(path, 1.0, "z")
    colors = None
    visual = getattr(mesh, "visual", None)
    if visual is not None and getattr(visual, "kind", None) in ("face", "vertex"):
        colors = np.asarray(visual.face_colors)[:, :3].astype(np.uint8)
    return np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64), colors, np.asarray(mesh.bounds)


def _read_scene_info(path: str | Path | None) -> dict:
    if path is None:
        return {}
    import yaml

    try:
        d = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as e:
        raise SynthlocError(f"{path}: cannot read scene description ({e})") from None
    if d is not None and not isinstance(d, dict):
        raise SynthlocError(f"{path}: expected a mapping")
    return d or {}


def frame_seed(seed: int, what: str, scene: str, traj: str, i: int, lighting: str = "") -> np.random.Generator:
    """The generator of one frame's random draws (depth noise ignores the lighting: depth never depends on it)."""
    return np.random.default_rng(stable_seed(seed, "render", what, scene, traj, lighting, i))


def render_sequence(
    mesh_path: str | Path,
    poses_path: str | Path,
    out_dir: str | Path,
    *,
    scene_yaml: str | Path | None = None,
    lighting: str = "on",
    camera: dict | Intrinsics,
    config: dict | RenderConfig | None = None,
    seed: int = 0,
    scene: str = "scene",
    traj: str = "traj",
    threads: int = 1,
    checks: dict | None = None,
    mesh_scale: float = 1.0,
) -> Path:
    """Render the trajectory `poses_path` (TUM, camera-to-world) in `mesh_path` into a TUM RGB-D folder.

    Writes, atomically, `out_dir/` with depth/ (uint16 PNG, 5000 = 1 m), rgb/, depth_gt/ (when depth noise is
    on), rgb.txt, depth.txt, groundtruth.txt, associations.txt, camera.yaml and gravity.txt. Stops, writing
    nothing, when the depth is implausible (`checks`, the config's block: a user mesh in centimetres read as
    metres, poses outside the mesh); `mesh_scale` is the scene's `scale`, named in the message.
    """
    from .io.checks import Checks, check_depth, frame_stats
    from .io.images import write_depth_png, write_rgb_png
    from .io.poses import read_tum_poses
    from .io.tum_folder import frame_name, write_gravity, write_sequence_lists

    cfg = config if isinstance(config, RenderConfig) else RenderConfig.from_dict(config)
    if lighting not in cfg.levels:
        raise SynthlocError(f"lighting {lighting!r}: expected one of {sorted(cfg.levels)}")
    level = cfg.levels[lighting]
    K = camera if isinstance(camera, Intrinsics) else Intrinsics.from_dict(camera, "config key camera")
    stamps, T = read_tum_poses(poses_path)
    names = [frame_name(t) for t in stamps]
    if len(set(names)) != len(names):
        raise SynthlocError(f"{poses_path}: timestamps repeat at microsecond precision; frame names would clash")
    V, F, colors, bounds = load_scene_mesh(mesh_path)
    lights = scene_lights(_read_scene_info(scene_yaml), bounds, cfg.lights)
    r = Renderer(V, F, K, colors, lights, cfg.lights)
    log.info(
        "render %s/%s/%s: %d frames %dx%d, %d faces (%d shading nodes), %d lights, noise %s, %d threads",
        scene,
        traj,
        lighting,
        len(T),
        K.width,
        K.height,
        len(F),
        r.grid.total,
        len(lights),
        "on" if cfg.noise.enabled else "off",
        threads,
    )
    out_dir = Path(out_dir)
    checks = Checks.from_config(checks)
    medians, valid = np.zeros(len(T)), np.zeros(len(T))
    with atomic_dir(out_dir) as tmp:
        for sub in ("depth", "rgb") + (("depth_gt",) if cfg.noise.enabled else ()):
            (tmp / sub).mkdir()

        def one(i: int) -> None:
            hits = r.cast(T[i])
            depth = hits.depth.reshape(K.height, K.width)
            medians[i], valid[i] = frame_stats(depth)
            if cfg.noise.enabled:
                write_depth_png(tmp / "depth_gt" / names[i], depth, DEPTH_SCALE)
                noisy = kinect_noise(depth, r.incidence(hits), K, cfg.noise, frame_seed(seed, "depth", scene, traj, i))
                write_depth_png(tmp / "depth" / names[i], noisy, DEPTH_SCALE)
            else:
                write_depth_png(tmp / "depth" / names[i], depth, DEPTH_SCALE)
            rgb = r.rgb(hits, level, frame_seed(seed, "rgb", scene, traj, i, lighting))
            write_rgb_png(tmp / "rgb" / names[i], rgb)

        with interrupt.cancelling_pool(threads) as ex:
            for _ in progress(ex.map(one, range(len(T))), total=len(T), desc=f"render {scene}/{traj}/{lighting}"):
                pass
        where = f"render {scene}/{traj}/{lighting} of {mesh_path} along {poses_path}"
        check_depth(medians, valid, checks, where, mesh_scale, f"scene {scene}'s scale", per_metre=False)
        write_sequence_lists(
            tmp,
            stamps,
            [f"depth/{n}" for n in names],
            [f"rgb/{n}" for n in names],
            T,
            source=f"synthloc render {scene}/{traj}/{lighting}",
        )
        write_camera_yaml(tmp / "camera.yaml", K, DEPTH_SCALE)
        write_gravity(tmp / "gravity.txt", (0.0, 0.0, -1.0))
    return out_dir


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule render_sequence: the trajectory `poses` rendered in the scene `mesh` under `conf["lighting"]` into the
    TUM folder `folder`."""
    render_sequence(
        inputs.mesh,
        inputs.poses,
        outputs.folder,
        scene_yaml=inputs.scene,
        lighting=conf["lighting"],
        camera=dict(conf["camera"]),
        config=dict(conf["render"]),
        seed=int(conf["seed"]),
        scene=conf["scene"],
        traj=conf["traj"],
        threads=threads,
        checks=dict(conf["checks"]),
        mesh_scale=float(conf["mesh_scale"]),
    )
