"""Kinect-like depth noise (Nguyen, Izadi, Lovell 2012) on clean z-depth: the sensor model of the render stage.

`DepthNoise` holds the `render.noise` config block (its defaults are the schema's); `kinect_noise` turns a clean
z-depth image and its per-pixel incidence angles into a noisy copy: axial Gaussian noise growing with depth and
incidence angle, disparity quantisation, and the dropouts a structured-light sensor has (grazing angles, depth
edges, out-of-range returns, random pixels). The draws come from the generator passed in, so a render stays
byte-identical for a seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Intrinsics


@dataclass(frozen=True)
class DepthNoise:
    """Kinect-like depth noise (Nguyen, Izadi, Lovell 2012), applied to z-depth in metres (`render.noise`).

    Axial sigma(z, theta) = a + b (z - z0)^2 + angular / sqrt(z) * theta^2 / (pi/2 - theta)^2, theta the angle
    between the ray and the surface normal; then disparity quantisation (disparity f b / z rounded to
    1/subpixel px; 0 = off); dropouts where theta > grazing_angle, near depth edges (relative jump > edge_jump,
    with probability edge_dropout), outside [min_depth, max_depth], and at random with probability dropout.
    """

    enabled: bool
    sigma_a: float
    sigma_b: float
    sigma_z0: float
    sigma_angular: float
    baseline: float
    subpixel: int
    grazing_angle: float
    edge_jump: float
    edge_dropout: float
    min_depth: float
    max_depth: float
    dropout: float

    def sigma(self, z: np.ndarray, theta: np.ndarray | float = 0.0) -> np.ndarray:
        """Axial standard deviation (m) at depth z (m) and incidence angle theta (radians)."""
        z = np.asarray(z, dtype=np.float64)
        th = np.minimum(np.asarray(theta, dtype=np.float64), np.radians(89.0))
        ang = self.sigma_angular / np.sqrt(np.maximum(z, 1e-6)) * th**2 / (np.pi / 2 - th) ** 2
        return self.sigma_a + self.sigma_b * (z - self.sigma_z0) ** 2 + ang


def kinect_noise(
    depth: np.ndarray, theta: np.ndarray, K: Intrinsics, noise: DepthNoise, rng: np.random.Generator
) -> np.ndarray:
    """Noisy copy of a clean z-depth image (H, W) given per-pixel incidence angles (radians)."""
    z = np.asarray(depth, dtype=np.float64)
    valid = z > 0
    th = theta.reshape(z.shape)
    out = z + noise.sigma(np.where(valid, z, 1.0), th) * rng.standard_normal(z.shape)
    if noise.subpixel > 0:
        fb = K.fx * noise.baseline
        disp = fb / np.maximum(out, 1e-6)
        disp = np.maximum(np.rint(disp * noise.subpixel), 1.0) / noise.subpixel
        out = fb / disp
    drop = ~valid | (th > np.radians(noise.grazing_angle))
    drop |= (out < noise.min_depth) | (out > noise.max_depth)
    edge = _depth_edges(z, noise.edge_jump)
    drop |= edge & (rng.random(z.shape) < noise.edge_dropout)
    if noise.dropout > 0:
        drop |= rng.random(z.shape) < noise.dropout
    out[drop] = 0.0
    return out.astype(np.float32)


def _depth_edges(z: np.ndarray, jump: float) -> np.ndarray:
    """Pixels next to a depth discontinuity (relative jump > `jump` to a 4-neighbour, or a hole), dilated once."""
    zp = np.pad(z, 1, mode="edge")
    c = zp[1:-1, 1:-1]
    e = np.zeros(z.shape, dtype=bool)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2)):
        nb = zp[dy : dy + z.shape[0], dx : dx + z.shape[1]]
        e |= (np.abs(nb - c) > jump * np.maximum(np.minimum(nb, c), 1e-6)) | ((nb > 0) != (c > 0))
    ep = np.pad(e, 1)
    return ep[1:-1, 1:-1] | ep[:-2, 1:-1] | ep[2:, 1:-1] | ep[1:-1, :-2] | ep[1:-1, 2:]
