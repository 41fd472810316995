"""The room: shell, openings, placement.

`Room` holds a procedural room being built: its size, its random stream (`rng`, shared with its `Kit`), the
shell (floor, ceiling, walls around a door and windows, skirting, frames), the placed `Item`s and the zones
kept clear (door swing, window fronts). Placement candidates are generators (`along_walls`, `near_wall_point`,
`in_frame`, `free_floor`); `place` takes the first that fits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..utils import SynthlocError
from ..utils import rng as make_rng
from .furniture import Kit
from .palette import ACCENTS, CARPETS, DARK, FABRICS, METAL, PAINTS, TILES, WHITE, WOODS
from .rounding import _r
from .shapes import Geo, rot

ROOM_TYPES = ("bathroom", "living_room", "office")
WALL_T = 0.12  # wall thickness (m)
GAP = 0.05  # minimum gap between furniture bounding boxes (m)
WALL_OFF = 0.02  # furniture stands this far from the wall (clear of the skirting board)
DOOR_W, DOOR_H = 0.9, 2.05
SKIRT_H, SKIRT_D = 0.08, 0.015


@dataclass
class Item:
    """A placed piece of furniture: its world bounding box and its placement (rotation R, translation t)."""

    name: str
    kind: str
    lo: np.ndarray
    hi: np.ndarray
    R: np.ndarray
    t: np.ndarray
    wall: int | None = None

    def local_size(self) -> tuple[float, float]:
        """Width and depth in the item's own frame."""
        w, d = np.abs(self.R.T @ (self.hi[:2] - self.lo[:2]))
        return float(w), float(d)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "kind": self.kind,
            "wall": self.wall,
            "footprint": _r([self.lo[0], self.lo[1], self.hi[0], self.hi[1]]),
            "z": _r([self.lo[2], self.hi[2]]),
        }


@dataclass
class Opening:
    kind: str
    wall: int
    u0: float
    u1: float
    z0: float
    z1: float

    def to_dict(self) -> dict:
        return {"kind": self.kind, "wall": self.wall, "u": _r([self.u0, self.u1]), "z": _r([self.z0, self.z1])}


def _overlap(lo1, hi1, lo2, hi2) -> bool:
    return bool(np.all(lo1 < hi2) and np.all(lo2 < hi1))


class Room:
    """A procedural room being built: size W x D x H (x, y, z; floor z = 0), walls 0-3 counter-clockwise from
    the wall at y = 0. Wall k runs from its corner along a_k = rot(k) (1, 0); its inward normal is rot(k) (0, 1)."""

    def __init__(self, room_type: str, size, seed: int, textures: bool = True):
        if room_type not in ROOM_TYPES:
            raise SynthlocError(f"room type {room_type!r}: expected one of {', '.join(ROOM_TYPES)}")
        self.type = room_type
        self.W, self.D, self.H = (float(v) for v in size)
        self.seed = int(seed)
        self.rng = make_rng("procedural-room", room_type, seed)
        self.kit = Kit(self.rng, textures)
        self.geo = Geo(textures)
        self.items: list[Item] = []
        self.blocked: list[tuple[np.ndarray, np.ndarray]] = []  # items and reserved zones (placement)
        self.fixtures: list[tuple[np.ndarray, np.ndarray]] = []  # shell parts protruding into the room
        self.openings: list[Opening] = []
        self.lights: list[list[float]] = []  # point-light positions (ceiling lamps, lamps' bulbs)
        self.light_kinds: list[str] = []
        self.counts: dict[str, int] = {}

    # -- wall frames ---------------------------------------------------------------------------------------
    def corner(self, k: int) -> np.ndarray:
        return np.array([(0.0, 0.0), (self.W, 0.0), (self.W, self.D), (0.0, self.D)][k % 4])

    def length(self, k: int) -> float:
        return self.W if k % 2 == 0 else self.D

    def wall_pose(self, k: int, u: float, off: float = WALL_OFF, z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        R = rot(k)
        xy = self.corner(k) + R @ np.array([u, off])
        return R, np.array([xy[0], xy[1], z])

    def wall_box(self, k, u0, u1, off0, off1, z0, z1) -> tuple[np.ndarray, np.ndarray]:
        """World AABB of the box u in [u0, u1], off (distance into the room) in [off0, off1], z in [z0, z1]."""
        R = rot(k)
        c = self.corner(k) + np.array([[u0, off0], [u1, off1]]) @ R.T
        return (np.array([c[:, 0].min(), c[:, 1].min(), z0]), np.array([c[:, 0].max(), c[:, 1].max(), z1]))

    # -- placement -----------------------------------------------------------------------------------------
    def fits(self, lo: np.ndarray, hi: np.ndarray, margin: float = 0.0) -> bool:
        """Inside the room (by `margin` from walls) and `GAP + margin` away from everything placed."""
        e = 1e-9
        if lo[0] < margin - e or lo[1] < margin - e or lo[2] < -e:
            return False
        if hi[0] > self.W - margin + e or hi[1] > self.D - margin + e or hi[2] > self.H - 0.05:
            return False
        g = GAP + margin
        return not any(_overlap(lo - g, hi + g, a, b) for a, b in self.blocked)

    def place(self, kind: str, g: Geo, cands, margin: float = 0.0) -> Item | None:
        """Put `g` at the first candidate placement (R, t, wall) where it fits; None when none does."""
        b = g.bounds()
        xy = np.array([[b[0, 0], b[0, 1]], [b[1, 0], b[0, 1]], [b[0, 0], b[1, 1]], [b[1, 0], b[1, 1]]])
        for R, t, wall in cands:
            c = xy @ R.T + t[:2]
            lo = np.array([c[:, 0].min(), c[:, 1].min(), b[0, 2] + t[2]])
            hi = np.array([c[:, 0].max(), c[:, 1].max(), b[1, 2] + t[2]])
            if self.fits(lo, hi, margin):
                n = self.counts.get(kind, 0)
                self.counts[kind] = n + 1
                item = Item(f"{kind}_{n}", kind, lo, hi, R, np.asarray(t, float), wall)
                self.items.append(item)
                self.blocked.append((lo, hi))
                self.geo.extend(g, R, t)
                return item
        return None

    def along_walls(self, w: float, walls=None, n: int = 40, off: float = WALL_OFF, z: float = 0.0, ends: bool = False):
        """Random placements with the item's back against a wall (at a wall end when `ends`)."""
        ws = list(range(4)) if walls is None else list(walls)
        for _ in range(n):
            k = ws[int(self.rng.integers(len(ws)))]
            span = self.length(k) - w - 2 * WALL_OFF
            if span < 0:
                continue
            if ends:
                u = WALL_OFF if self.rng.random() < 0.5 else WALL_OFF + span
            else:
                u = WALL_OFF + self.rng.uniform(0, span)
            R, t = self.wall_pose(k, u, off, z)
            yield R, t, k

    def near_wall_point(self, k: int, w: float, target_xy, n: int = 12, off: float = WALL_OFF):
        """Placements on wall k centred as near as possible to the projection of `target_xy`, then random."""
        a = rot(k) @ np.array([1.0, 0.0])
        u = float((np.asarray(target_xy) - self.corner(k)) @ a) - w / 2
        span = self.length(k) - w - 2 * WALL_OFF
        if span >= 0:
            for du in [0.0] + list(self.rng.normal(0, 0.4, n)):
                R, t = self.wall_pose(k, float(np.clip(u + du, WALL_OFF, WALL_OFF + span)), off)
                yield R, t, k
        yield from self.along_walls(w, walls=[k], n=n, off=off)

    def in_frame(self, parent: Item, x: float, y: float, k: int = 0, z: float = 0.0):
        """One placement in a placed item's local frame (x, y), rotated by k * 90 degrees relative to it."""
        R = parent.R @ rot(k)
        xy = parent.t[:2] + parent.R @ np.array([x, y])
        yield R, np.array([xy[0], xy[1], parent.t[2] + z]), parent.wall

    def free_floor(self, w: float, d: float, n: int = 60, margin: float = 0.0):
        """Random placements anywhere on the floor (rotation a multiple of 90 degrees)."""
        for _ in range(n):
            k = int(self.rng.integers(4))
            ex, ey = (w, d) if k % 2 == 0 else (d, w)
            if self.W - 2 * margin - ex <= 0 or self.D - 2 * margin - ey <= 0:
                continue
            cx = self.rng.uniform(margin + ex / 2, self.W - margin - ex / 2)
            cy = self.rng.uniform(margin + ey / 2, self.D - margin - ey / 2)
            R = rot(k)
            xy = np.array([cx, cy]) - R @ np.array([w / 2, d / 2])
            yield R, np.array([xy[0], xy[1], 0.0]), None

    # -- shell ---------------------------------------------------------------------------------------------
    def make_openings(self) -> None:
        """A door on one wall and type-dependent windows; reserve the door's swing zone and window fronts."""
        rng, H = self.rng, self.H
        k = int(rng.integers(4))
        L = self.length(k)
        u0 = float(rng.uniform(0.25, max(0.25, L - DOOR_W - 0.25)))
        door_h = min(DOOR_H, H - 0.3)
        self.openings.append(Opening("door", k, u0, u0 + DOOR_W, 0.0, door_h))
        self.blocked.append(self.wall_box(k, u0 - 0.15, u0 + DOOR_W + 0.15, 0.0, 1.0, 0.0, H))
        self.fixtures.append(self.wall_box(k, u0 - 0.07, u0 + DOOR_W + 0.07, 0.0, 0.02, 0.0, door_h + 0.07))
        n_win = {
            "bathroom": int(rng.integers(0, 2)),
            "living_room": int(rng.integers(1, 4)),
            "office": int(rng.integers(1, 4)),
        }[self.type]
        for _ in range(n_win):
            for _try in range(20):
                kw = int(rng.integers(4))
                if kw == k and rng.random() < 0.7:
                    continue
                L = self.length(kw)
                if L < 1.8:
                    continue
                w = float(rng.uniform(0.8, min(1.8, L - 1.0)))
                u = float(rng.uniform(0.5, L - w - 0.5))
                sill = float(rng.uniform(1.2, 1.4) if self.type == "bathroom" else rng.uniform(0.85, 1.0))
                top = min(sill + float(rng.uniform(1.0, 1.4)), H - 0.25)
                if top - sill < 0.5:
                    continue
                if any(o.wall == kw and u < o.u1 + 0.4 and o.u0 < u + w + 0.4 for o in self.openings):
                    continue
                self.openings.append(Opening("window", kw, u, u + w, sill, top))
                self.blocked.append(self.wall_box(kw, u - 0.05, u + w + 0.05, 0.0, 0.45, sill - 0.05, top))
                self.fixtures.append(self.wall_box(kw, u - 0.05, u + w + 0.05, 0.0, 0.04, sill - 0.02, sill + 0.02))
                break

    def build_shell(self) -> None:
        """Floor, ceiling, walls around the openings, door leaf and casing, window frames and sills, skirting."""
        kit, W, D, H, T = self.kit, self.W, self.D, self.H, WALL_T
        floor_col, floor_pat, wall_mats, tile_h, ceil_pat = self._materials()
        self.geo.box((-T, -T, -0.05), (W + T, D + T, 0.0), floor_col, floor_pat)
        self.geo.box((-T, -T, H), (W + T, D + T, H + 0.05), (242, 242, 238), ceil_pat)
        skirt = kit.colour([WHITE, (150, 111, 72), (200, 200, 195), DARK])
        for k in range(4):
            L = self.length(k)
            u_lo, u_hi = (-T, L + T) if k % 2 == 0 else (0.0, L)
            ops = [o for o in self.openings if o.wall == k]
            us = sorted({u_lo, u_hi} | {o.u0 for o in ops} | {o.u1 for o in ops})
            zs = sorted({0.0, H} | {o.z0 for o in ops} | {o.z1 for o in ops} | ({tile_h} if 0 < tile_h < H else set()))
            colour, pat, low_colour, low_pat = wall_mats[k]
            for ua, ub in zip(us[:-1], us[1:]):
                for za, zb in zip(zs[:-1], zs[1:]):
                    um, zm = (ua + ub) / 2, (za + zb) / 2
                    if any(o.u0 < um < o.u1 and o.z0 < zm < o.z1 for o in ops):
                        continue
                    lo, hi = self.wall_box(k, ua, ub, -T, 0.0, za, zb)
                    low = zm < tile_h
                    self.geo.box(lo, hi, low_colour if low else colour, low_pat if low else pat)
            self._skirting(k, ops, skirt)
            for o in ops:
                (self._door if o.kind == "door" else self._window)(o)

    def _materials(self):
        kit, t = self.kit, self.type
        if t == "bathroom":
            c1, c2 = kit.colour(TILES, 0.03), kit.colour(TILES, 0.03)
            floor = (c1, kit.pattern("checker", kit.u(0.2, 0.4), 0.04, colour2=c2))
            tile_c = kit.colour(TILES, 0.03)
            tile_p = kit.pattern("tiles", kit.u(0.15, 0.3), 0.05)
            tile_h = kit.u(1.2, 2.1) if kit.chance(0.8) else self.H
            ceil = kit.pattern("noise", 0.3, 0.02)
        elif t == "living_room":
            if kit.chance(0.75):
                floor = (kit.colour(WOODS), kit.pattern("wood", kit.u(0.12, 0.2), 0.09, along=int(kit.rng.integers(2))))
            else:
                floor = (kit.colour(CARPETS + FABRICS[3:4]), kit.pattern("noise", 0.08, 0.07))
            tile_c, tile_p, tile_h = None, None, 0.0
            ceil = kit.pattern("noise", 0.3, 0.02)
        else:
            if kit.chance(0.6):
                floor = (kit.colour(CARPETS), kit.pattern("noise", 0.1, 0.08))
            else:
                c = kit.colour(CARPETS)
                floor = (c, kit.pattern("checker", 0.5, 0.05, colour2=tuple(int(v * 0.9) for v in c)))
            tile_c, tile_p, tile_h = None, None, 0.0
            ceil = kit.pattern("tiles", 0.6, 0.03)
        base = kit.colour(PAINTS, 0.04)
        if t == "living_room" and kit.chance(0.4):
            c2 = tuple(int(v * 0.9) for v in base)
            base_pat = kit.pattern("stripes", kit.u(0.15, 0.3), 0.0, colour2=c2)
        else:
            base_pat = kit.pattern("noise", 0.3, 0.03)
        accent = int(kit.rng.integers(4)) if kit.chance(0.6) else -1
        mats = []
        for k in range(4):
            col = kit.colour(ACCENTS + PAINTS, 0.04) if k == accent else base
            mats.append((col, base_pat, tile_c, tile_p))
        return floor[0], floor[1], mats, tile_h, ceil

    def _skirting(self, k: int, ops: list[Opening], colour) -> None:
        L = self.length(k)
        a, b = (0.0, L) if k % 2 == 0 else (SKIRT_D, L - SKIRT_D)
        cuts = sorted((o.u0 - 0.07, o.u1 + 0.07) for o in ops if o.kind == "door")
        segs, cur = [], a
        for c0, c1 in cuts:
            if c0 > cur:
                segs.append((cur, c0))
            cur = max(cur, c1)
        if cur < b:
            segs.append((cur, b))
        for u0, u1 in segs:
            self.geo.box(*self.wall_box(k, u0, u1, 0.0, SKIRT_D, 0.0, SKIRT_H), colour)

    def _door(self, o: Opening) -> None:
        kit, k, T = self.kit, o.wall, WALL_T
        leaf = kit.colour(WOODS + [WHITE, (200, 200, 195)])
        casing = kit.colour([WHITE, (150, 111, 72), (230, 230, 225)])
        self.geo.box(
            *self.wall_box(k, o.u0, o.u1, -T + 0.01, -T + 0.05, 0.0, o.z1),
            leaf,
            kit.pattern("wood", 0.15, 0.04, along=0),
        )
        self.geo.box(*self.wall_box(k, o.u1 - 0.16, o.u1 - 0.05, -T + 0.05, -T + 0.1, 0.98, 1.02), METAL)
        self.geo.box(*self.wall_box(k, o.u0 - 0.07, o.u0, 0.0, 0.02, 0.0, o.z1 + 0.07), casing)
        self.geo.box(*self.wall_box(k, o.u1, o.u1 + 0.07, 0.0, 0.02, 0.0, o.z1 + 0.07), casing)
        self.geo.box(*self.wall_box(k, o.u0, o.u1, 0.0, 0.02, o.z1, o.z1 + 0.07), casing)

    def _window(self, o: Opening) -> None:
        k, T = o.wall, WALL_T
        frame = self.kit.colour([WHITE, (230, 230, 225), DARK, (150, 111, 72)], 0.03)
        f0, f1, fw = -T / 2 - 0.025, -T / 2 + 0.025, 0.05
        parts = [
            (o.u0, o.u0 + fw, o.z0, o.z1),
            (o.u1 - fw, o.u1, o.z0, o.z1),
            (o.u0 + fw, o.u1 - fw, o.z0, o.z0 + fw),
            (o.u0 + fw, o.u1 - fw, o.z1 - fw, o.z1),
        ]
        if o.u1 - o.u0 > 1.0:
            m = (o.u0 + o.u1) / 2
            parts.append((m - fw / 2, m + fw / 2, o.z0 + fw, o.z1 - fw))
        for u0, u1, z0, z1 in parts:
            self.geo.box(*self.wall_box(k, u0, u1, f0, f1, z0, z1), frame)
        self.geo.box(*self.wall_box(k, o.u0 - 0.05, o.u1 + 0.05, f1, 0.04, o.z0 - 0.02, o.z0 + 0.02), frame)

    def ceiling_lights(self) -> None:
        kit, W, D, H = self.kit, self.W, self.D, self.H
        if self.type == "office":
            nx, ny = max(1, round(W / 2.5)), max(1, round(D / 2.5))
            for i in range(nx):
                for j in range(ny):
                    cx, cy = W * (i + 0.5) / nx, D * (j + 0.5) / ny
                    self.geo.box((cx - 0.3, cy - 0.3, H - 0.03), (cx + 0.3, cy + 0.3, H), (250, 250, 245))
                    self.lights.append(_r([cx, cy, H - 0.05]))
                    self.light_kinds.append("ceiling")
        else:
            cx, cy = W / 2 + kit.u(-0.3, 0.3), D / 2 + kit.u(-0.3, 0.3)
            r = kit.u(0.15, 0.25)
            self.geo.cylinder(cx, cy, H - 0.06, H, r, (250, 250, 240), 20)
            self.lights.append(_r([cx, cy, H - 0.1]))
            self.light_kinds.append("ceiling")

    def add_lamp_light(self, item: Item, local_xyz) -> None:
        p = np.asarray(local_xyz, float)
        xy = item.t[:2] + item.R @ p[:2]
        self.lights.append(_r([xy[0], xy[1], item.t[2] + p[2]]))
        self.light_kinds.append("lamp")
