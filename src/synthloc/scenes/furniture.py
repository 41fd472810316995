"""Furniture builders: each returns a `Geo` of one item, with colours and patterns drawn from the room's `Kit`.

Items are built in a local frame: x in [0, w] along the wall, y in [0, d] away from it (the item's front
faces +y), z up from the floor. Chairs are the exception: they face -y (their back is at y = d). `Room.place`
rotates and translates them into the room. Every builder draws from `kit.rng` in a fixed order (the scene
bytes depend on it).
"""

from __future__ import annotations

import numpy as np

from .albedo import Pattern
from .palette import ACCENTS, BOOKS, CERAMIC, DARK, FABRICS, LEAF, METAL, PAINTS, POT, SCREEN, WHITE, WOODS
from .shapes import Geo


class Kit:
    """Colour and pattern choices for one room, drawn from its rng (so that rooms of a type differ)."""

    def __init__(self, rng: np.random.Generator, textures: bool):
        self.rng = rng
        self.textures = textures
        self._pseed = int(rng.integers(1 << 30))

    def colour(self, palette, jitter: float = 0.08) -> tuple:
        c = np.asarray(palette[int(self.rng.integers(len(palette)))], dtype=np.float64)
        c = c * (1 + self.rng.uniform(-jitter, jitter)) + self.rng.uniform(-6, 6, 3)
        return tuple(int(v) for v in np.clip(np.round(c), 0, 255))

    def pattern(self, kind: str, scale: float, strength: float = 0.08, colour2=None, along: int = 0) -> Pattern:
        self._pseed += 1
        return Pattern(kind, float(scale), float(strength), colour2, along, self._pseed)

    def u(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)


def _legs(g: Geo, x0, y0, x1, y1, z1, leg, colour) -> None:
    lo = np.array([[x0, y0, 0], [x1 - leg, y0, 0], [x0, y1 - leg, 0], [x1 - leg, y1 - leg, 0]], float)
    g.boxes(lo, lo + [leg, leg, z1], np.tile(colour, (4, 1)))


def sofa(kit: Kit, w: float, d: float, h: float, arm_h: float = 0.62, n_seats: int | None = None) -> Geo:
    g = Geo(kit.textures)
    fab = kit.colour(FABRICS)
    pat = kit.pattern("noise", 0.06, 0.06)
    arm, base_z, seat_z = 0.14, 0.1, 0.42
    _legs(g, 0.04, 0.04, w - 0.04, d - 0.04, base_z, 0.05, kit.colour(WOODS[3:4] + [DARK]))
    g.box((arm, 0, base_z), (w - arm, d, seat_z), fab, pat)
    g.box((0, 0, base_z), (arm, d, arm_h), fab, pat)
    g.box((w - arm, 0, base_z), (w, d, arm_h), fab, pat)
    g.box((arm, 0, seat_z), (w - arm, 0.22, h), fab, pat)
    n = n_seats or max(1, min(3, int((w - 2 * arm) / 0.6)))
    cw = (w - 2 * arm) / n
    cush = tuple(int(c) for c in np.clip(np.asarray(fab) * 1.08, 0, 255))
    for i in range(n):
        x0 = arm + i * cw
        g.box((x0 + 0.005, 0.22, seat_z), (x0 + cw - 0.005, d - 0.02, seat_z + 0.1), cush, pat)
        if h - seat_z > 0.35:
            g.box((x0 + 0.02, 0.22, seat_z + 0.1), (x0 + cw - 0.02, 0.36, h - 0.06), cush, pat)
    return g


def table(kit: Kit, w: float, d: float, h: float, wood=None, objects: bool = True, shelf: bool = False) -> Geo:
    g = Geo(kit.textures)
    wood = wood or kit.colour(WOODS)
    g.box((0, 0, h - 0.04), (w, d, h), wood, kit.pattern("wood", 0.09, 0.07, along=0))
    _legs(g, 0.04, 0.04, w - 0.04, d - 0.04, h - 0.04, 0.05, wood)
    if shelf:
        g.box((0.1, 0.1, 0.12), (w - 0.1, d - 0.1, 0.14), wood)
    if objects:
        _table_objects(g, kit, 0.08, 0.08, w - 0.08, d - 0.08, h)
    return g


def _table_objects(g: Geo, kit: Kit, x0, y0, x1, y1, z) -> None:
    """A few small things on a surface: a stack of books, a bowl or a vase (inside the given rectangle)."""
    if x1 - x0 < 0.35 or y1 - y0 < 0.2:
        return
    if kit.chance(0.7):
        bw, bd = kit.u(0.15, 0.25), kit.u(0.12, 0.18)
        bx, by = kit.u(x0, x1 - bw), kit.u(y0, y1 - bd)
        hs = np.cumsum([0] + [kit.u(0.02, 0.05) for _ in range(int(kit.rng.integers(1, 4)))])
        lo = np.array([[bx, by, z + a] for a in hs[:-1]])
        hi = np.array([[bx + bw, by + bd, z + b] for b in hs[1:]])
        g.boxes(lo, hi, np.array([kit.colour(BOOKS) for _ in range(len(lo))]))
        left, right = (x0, bx - 0.03), (bx + bw + 0.03, x1)
        x0, x1 = left if left[1] - left[0] > right[1] - right[0] else right
    if x1 - x0 > 0.2 and kit.chance(0.7):
        r = min(0.09, (x1 - x0) / 2 - 0.01, (y1 - y0) / 2 - 0.01)
        cx, cy = kit.u(x0 + r, x1 - r), kit.u(y0 + r, y1 - r)
        if kit.chance(0.5):
            g.cylinder(cx, cy, z, z + kit.u(0.15, 0.3), r * 0.6, kit.colour(ACCENTS + [WHITE]), 12)
        else:
            g.cylinder(cx, cy, z, z + 0.07, r, kit.colour(ACCENTS + [WHITE]), 14)


def cabinet(kit: Kit, w: float, d: float, h: float, n_doors: int = 2, drawers: bool = False, colour=None) -> Geo:
    """A box body on a plinth with door or drawer fronts (proud by 1.5 cm) and handles."""
    g = Geo(kit.textures)
    col = colour or kit.colour(WOODS + [WHITE, (200, 200, 195)])
    pat = kit.pattern("wood", 0.12, 0.05, along=0)
    g.box((0.02, 0.0, 0.0), (w - 0.02, d - 0.04, 0.08), DARK)
    g.box((0, 0, 0.08), (w, d, h), col, pat)
    front = tuple(int(c) for c in np.clip(np.asarray(col) * 0.93, 0, 255))
    if drawers:
        n = max(2, int((h - 0.1) / 0.3))
        z = np.linspace(0.1, h - 0.02, n + 1)
        lo = np.array([[0.02, d, z[i] + 0.01] for i in range(n)])
        hi = np.array([[w - 0.02, d + 0.015, z[i + 1] - 0.01] for i in range(n)])
        g.boxes(lo, hi, np.tile(front, (n, 1)))
        hz = (z[:-1] + z[1:]) / 2
        hl = np.array([[w / 2 - 0.06, d + 0.015, a - 0.01] for a in hz])
        g.boxes(hl, hl + [0.12, 0.02, 0.02], np.tile(METAL, (n, 1)))
    else:
        n = max(1, n_doors)
        x = np.linspace(0.02, w - 0.02, n + 1)
        lo = np.array([[x[i] + 0.005, d, 0.1] for i in range(n)])
        hi = np.array([[x[i + 1] - 0.005, d + 0.015, h - 0.02] for i in range(n)])
        g.boxes(lo, hi, np.tile(front, (n, 1)))
        hx = [x[i + 1] - 0.05 if i % 2 == 0 else x[i] + 0.03 for i in range(n)]
        hl = np.array([[a, d + 0.015, h - 0.2] for a in hx])
        g.boxes(hl, hl + [0.02, 0.02, 0.1], np.tile(METAL, (n, 1)))
    return g


def tv_unit(kit: Kit, w: float, d: float, h: float) -> Geo:
    g = cabinet(kit, w, d, h, n_doors=int(kit.rng.integers(2, 4)))
    tw = min(w - 0.1, kit.u(0.8, 1.3))
    th = tw * 0.58
    x0 = (w - tw) / 2
    yc = d * 0.5
    g.box((w / 2 - 0.15, yc - 0.1, h), (w / 2 + 0.15, yc + 0.1, h + 0.02), DARK)
    g.box((w / 2 - 0.03, yc - 0.02, h + 0.02), (w / 2 + 0.03, yc + 0.02, h + 0.08), DARK)
    g.box((x0, yc - 0.03, h + 0.08), (x0 + tw, yc + 0.02, h + 0.08 + th), DARK)
    g.box((x0 + 0.015, yc + 0.02, h + 0.095), (x0 + tw - 0.015, yc + 0.025, h + 0.065 + th), SCREEN)
    return g


def bookshelf(kit: Kit, w: float, d: float, h: float, binders: bool = False) -> Geo:
    g = Geo(kit.textures)
    wood = kit.colour(WOODS + [WHITE])
    pat = kit.pattern("wood", 0.1, 0.05, along=0)
    t = 0.02
    g.box((0, 0, 0), (t, d, h), wood, pat)
    g.box((w - t, 0, 0), (w, d, h), wood, pat)
    g.box((t, 0, h - t), (w - t, d, h), wood)
    g.box((t, 0, 0), (w - t, 0.01, h - t), tuple(int(c * 0.85) for c in wood))
    n = max(2, int(h / 0.38))
    zs = np.linspace(0.06, h - t, n + 1)[:-1]
    g.boxes(
        np.array([[t, 0.01, z - t] for z in zs]), np.array([[w - t, d, z] for z in zs]), np.tile(wood, (len(zs), 1))
    )
    space = (h - t - 0.06) / n
    lo, hi, cols = [], [], []
    for z in zs:
        x = t + kit.u(0.0, 0.08)
        while x < w - t - 0.06:
            if kit.chance(0.12):  # a gap, or an ornament box
                bw = kit.u(0.08, 0.2)
                if kit.chance(0.5) and x + bw < w - t:
                    lo.append([x, d * 0.3, z]), hi.append([x + bw, d - 0.02, z + min(space - 0.05, 0.12)])
                    cols.append(kit.colour(ACCENTS))
                x += bw + 0.01
                continue
            bw = kit.u(0.05, 0.09) if binders else kit.u(0.02, 0.05)
            if x + bw > w - t:
                break
            bh = min(space - 0.04, kit.u(0.26, 0.32) if binders else kit.u(0.15, 0.3))
            lo.append([x, kit.u(0.02, 0.06), z]), hi.append([x + bw, d - 0.01, z + bh])
            cols.append(kit.colour(BOOKS, 0.15))
            x += bw + kit.u(0.0, 0.005)
    if lo:
        g.boxes(np.array(lo), np.array(hi), np.array(cols))
    return g


def lamp(g: Geo, kit: Kit, cx: float, cy: float, z0: float, height: float, shade_r: float) -> np.ndarray:
    """A lamp standing at (cx, cy, z0): base, pole, shade. Returns the light's position (just below the closed
    shade, so that shadow rays towards it are not blocked by the shade itself)."""
    g.cylinder(cx, cy, z0, z0 + 0.03, min(0.14, shade_r * 0.8), kit.colour([METAL, DARK, (180, 150, 90)]), 14)
    g.cylinder(cx, cy, z0 + 0.03, z0 + height - 0.2, 0.012, METAL, 8)
    g.cylinder(
        cx, cy, z0 + height - 0.25, z0 + height, shade_r, kit.colour([WHITE, (230, 215, 180), (200, 190, 170)]), 18
    )
    return np.array([cx, cy, z0 + height - 0.28])


def plant(kit: Kit, size: float) -> Geo:
    g = Geo(kit.textures)
    r = size / 2
    pr = r * kit.u(0.45, 0.6)
    ph = kit.u(0.25, 0.4)
    g.cylinder(r, r, 0, ph, pr, kit.colour([POT, (200, 200, 195), DARK, (90, 110, 120)]), 14)
    leaf = kit.colour([LEAF, (80, 130, 60), (50, 100, 70)])
    pat = kit.pattern("noise", 0.05, 0.15)
    g.cylinder(r, r, ph, ph + 0.15, 0.015, (90, 70, 50), 6)
    top = ph + 0.1 + r * 0.85
    g.sphere((r, r, top), r * 0.85, leaf, pat, squash=kit.u(0.9, 1.3))
    return g


def rug(kit: Kit, w: float, d: float) -> Geo:
    g = Geo(kit.textures)
    kind = ["stripes", "checker", "noise"][int(kit.rng.integers(3))]
    c1, c2 = kit.colour(FABRICS + ACCENTS), kit.colour(PAINTS + FABRICS)
    g.box((0, 0, 0.0), (w, d, 0.012), c1, kit.pattern(kind, kit.u(0.1, 0.25), 0.08, colour2=c2))
    return g


def picture(kit: Kit, w: float, h: float, z0: float) -> Geo:
    """A framed picture hanging on a wall: local y = 0 is the wall, bottom edge at z0."""
    g = Geo(kit.textures)
    f = kit.colour([DARK, WHITE, (150, 111, 72), (190, 160, 80)])
    t, fw = 0.03, 0.04
    g.box((fw, 0, z0 + fw), (w - fw, 0.015, z0 + h - fw), kit.colour(PAINTS), kit.pattern("art", max(w, h) / 8, 0.12))
    g.box((0, 0, z0), (fw, t, z0 + h), f)
    g.box((w - fw, 0, z0), (w, t, z0 + h), f)
    g.box((fw, 0, z0), (w - fw, t, z0 + fw), f)
    g.box((fw, 0, z0 + h - fw), (w - fw, t, z0 + h), f)
    return g


def radiator(kit: Kit, w: float, z0: float, z1: float) -> Geo:
    g = Geo(kit.textures)
    n = max(3, int(w / 0.06))
    x = np.linspace(0, w, n + 1)[:-1]
    col = kit.colour([WHITE, (225, 225, 220)], 0.03)
    g.boxes(
        np.stack([x + 0.005, np.full(n, 0.04), np.full(n, z0)], 1),
        np.stack([x + 0.045, np.full(n, 0.1), np.full(n, z1)], 1),
        np.tile(col, (n, 1)),
    )
    g.box((0, 0.0, z0 + 0.05), (w, 0.04, z1 - 0.05), tuple(int(c * 0.95) for c in col))
    return g


def desk(kit: Kit, w: float, d: float, h: float) -> Geo:
    g = Geo(kit.textures)
    top = kit.colour(WOODS + [WHITE, (200, 200, 195)])
    frame = kit.colour([METAL, DARK, WHITE])
    g.box((0, 0, h - 0.03), (w, d, h), top, kit.pattern("wood", 0.1, 0.05, along=0))
    if kit.chance(0.5):
        _legs(g, 0.03, 0.03, w - 0.03, d - 0.03, h - 0.03, 0.05, frame)
        g.box((0.08, 0.03, h - 0.35), (w - 0.08, 0.05, h - 0.05), frame)  # modesty panel
    else:
        g.box((0.0, 0.02, 0), (0.03, d - 0.02, h - 0.03), top)
        g.box((w - 0.03, 0.02, 0), (w, d - 0.02, h - 0.03), top)
        g.box((0.03, 0.02, h - 0.45), (w - 0.03, 0.04, h - 0.05), top)
    # monitor, keyboard, mouse, a mug, papers; a PC tower under the desk
    n_mon = 2 if w > 1.45 and kit.chance(0.4) else 1
    mw = kit.u(0.5, 0.62)
    xs = [w / 2 - mw / 2] if n_mon == 1 else [w / 2 - mw - 0.01, w / 2 + 0.01]
    for x0 in xs:
        g.box((x0 + mw / 2 - 0.12, 0.08, h), (x0 + mw / 2 + 0.12, 0.26, h + 0.015), DARK)
        g.box((x0 + mw / 2 - 0.025, 0.1, h + 0.015), (x0 + mw / 2 + 0.025, 0.13, h + 0.12), DARK)
        g.box((x0, 0.13, h + 0.1), (x0 + mw, 0.16, h + 0.1 + mw * 0.6), DARK)
        g.box(
            (x0 + 0.01, 0.16, h + 0.11),
            (x0 + mw - 0.01, 0.165, h + 0.09 + mw * 0.6),
            kit.colour([SCREEN, (40, 60, 90), (60, 80, 70)]),
        )
    g.box((w / 2 - 0.22, d - 0.3, h), (w / 2 + 0.22, d - 0.15, h + 0.02), kit.colour([DARK, WHITE]))
    g.box((w / 2 + 0.3, d - 0.26, h), (w / 2 + 0.36, d - 0.16, h + 0.03), DARK)
    if w > 1.1:
        g.cylinder(0.15, d - 0.2, h, h + 0.1, 0.04, kit.colour(ACCENTS + [WHITE]), 12)
        g.box((w - 0.35, d - 0.4, h), (w - 0.06, d - 0.1, h + 0.01), WHITE)
    if kit.chance(0.6):
        side = 0.06 if kit.chance(0.5) else w - 0.26
        g.box((side, 0.1, 0.01), (side + 0.2, 0.55, 0.45), kit.colour([DARK, (60, 60, 65), WHITE]))
    return g


def office_chair(kit: Kit, w: float, d: float, h: float) -> Geo:
    """Faces -y: seat front at y = 0, back at y = d."""
    g = Geo(kit.textures)
    cx, cy = w / 2, d / 2
    g.box((0.02, cy - 0.03, 0.03), (w - 0.02, cy + 0.03, 0.07), DARK)
    g.box((cx - 0.03, 0.02, 0.03), (cx + 0.03, d - 0.02, 0.07), DARK)
    g.cylinder(cx, cy, 0.07, 0.42, 0.025, METAL, 10)
    fab = kit.colour(FABRICS)
    pat = kit.pattern("noise", 0.04, 0.06)
    g.box((0.04, 0.02, 0.42), (w - 0.04, d - 0.08, 0.5), fab, pat)
    g.box((cx - 0.03, d - 0.08, 0.45), (cx + 0.03, d - 0.04, 0.58), DARK)
    g.box((0.06, d - 0.08, 0.58), (w - 0.06, d, h), fab, pat)
    return g


def chair(kit: Kit, w: float, d: float, h: float, wood=None) -> Geo:
    """A plain four-legged chair facing -y (back at y = d)."""
    g = Geo(kit.textures)
    wood = wood or kit.colour(WOODS + [DARK, WHITE])
    _legs(g, 0.02, 0.02, w - 0.02, d - 0.02, 0.43, 0.035, wood)
    g.box((0.0, 0.0, 0.43), (w, d, 0.47), wood)
    g.box((0.02, d - 0.035, 0.47), (0.055, d, h), wood)
    g.box((w - 0.055, d - 0.035, 0.47), (w - 0.02, d, h), wood)
    g.box((0.02, d - 0.03, h - 0.2), (w - 0.02, d - 0.005, h), wood)
    if kit.chance(0.5):
        g.box((0.03, 0.03, 0.47), (w - 0.03, d - 0.05, 0.5), kit.colour(FABRICS))
    return g


def filing_cabinet(kit: Kit, w: float, d: float, h: float) -> Geo:
    return cabinet(kit, w, d, h, drawers=True, colour=kit.colour([METAL, (120, 125, 130), WHITE, DARK]))


def whiteboard(kit: Kit, w: float, h: float, z0: float) -> Geo:
    g = Geo(kit.textures)
    g.box((0, 0, z0), (w, 0.02, z0 + h), METAL)
    g.box((0.02, 0.02, z0 + 0.02), (w - 0.02, 0.025, z0 + h - 0.02), (245, 246, 248), kit.pattern("noise", 0.15, 0.02))
    g.box((0.1, 0.02, z0 - 0.02), (w - 0.1, 0.08, z0), METAL)
    g.boxes(
        np.array([[0.3, 0.03, z0], [0.45, 0.03, z0]]),
        np.array([[0.42, 0.05, z0 + 0.02], [0.57, 0.05, z0 + 0.02]]),
        np.array([(30, 60, 160), (170, 30, 30)]),
    )
    return g


def bathtub(kit: Kit, w: float, d: float, h: float) -> Geo:
    g = Geo(kit.textures)
    outer = kit.colour([CERAMIC, (235, 235, 230), (220, 230, 235)], 0.02)
    inner = tuple(int(c * 0.96) for c in outer)
    t = 0.07
    g.box((0, 0, 0), (w, d, 0.12), outer)
    g.box((0, 0, 0.12), (t, d, h), outer)
    g.box((w - t, 0, 0.12), (w, d, h), outer)
    g.box((t, 0, 0.12), (w - t, t, h), outer)
    g.box((t, d - t, 0.12), (w - t, d, h), outer)
    g.box((t, t, 0.12), (w - t, d - t, 0.14), inner)
    # tap and a shower hose holder on the wall end
    g.cylinder(w - 0.15, 0.035, h, h + 0.12, 0.015, METAL, 8)
    g.box((w - 0.17, 0.035, h + 0.1), (w - 0.13, 0.15, h + 0.12), METAL)
    g.box((w - 0.3, 0.0, h + 0.7), (w - 0.27, 0.03, h + 1.4), METAL)
    g.cylinder(w - 0.285, 0.08, h + 1.35, h + 1.4, 0.05, METAL, 12)
    return g


def toilet(kit: Kit, w: float, d: float) -> Geo:
    g = Geo(kit.textures)
    c = kit.colour([CERAMIC], 0.02)
    g.box((w / 2 - 0.12, 0.15, 0), (w / 2 + 0.12, d - 0.2, 0.3), c)
    g.cylinder(w / 2, d - 0.24, 0.25, 0.4, min(0.19, w / 2 - 0.01), c, 18)
    g.box((w / 2 - 0.12, 0.18, 0.25), (w / 2 + 0.12, d - 0.3, 0.4), c)
    g.cylinder(w / 2, d - 0.24, 0.4, 0.43, min(0.2, w / 2), kit.colour([WHITE, (60, 60, 60), (150, 111, 72)]), 18)
    g.box((0.02, 0.0, 0.4), (w - 0.02, 0.18, 0.8), c)
    g.box((0.0, 0.0, 0.8), (w, 0.2, 0.83), c)
    g.box((w / 2 - 0.03, 0.08, 0.83), (w / 2 + 0.03, 0.12, 0.845), METAL)
    return g


def vanity(kit: Kit, w: float, d: float, h: float) -> Geo:
    g = cabinet(kit, w, d - 0.03, h - 0.04, n_doors=2 if w > 0.7 else 1)
    g.box(
        (0, 0, h - 0.04),
        (w, d, h),
        kit.colour([(230, 230, 225), (60, 60, 62), (200, 190, 175)]),
        kit.pattern("noise", 0.03, 0.05),
    )
    g.cylinder(w / 2, d / 2 + 0.03, h, h + 0.12, min(0.2, w / 2 - 0.05), CERAMIC, 20)
    g.cylinder(w / 2, d / 2 + 0.03, h + 0.12, h + 0.121, min(0.16, w / 2 - 0.08), (205, 210, 215), 20)
    g.cylinder(w / 2, 0.06, h, h + 0.28, 0.015, METAL, 8)
    g.box((w / 2 - 0.015, 0.06, h + 0.25), (w / 2 + 0.015, 0.2, h + 0.28), METAL)
    return g


def mirror(kit: Kit, w: float, h: float, z0: float) -> Geo:
    g = Geo(kit.textures)
    g.box((0, 0, z0), (w, 0.02, z0 + h), kit.colour([METAL, WHITE, DARK]))
    g.box((0.02, 0.02, z0 + 0.02), (w - 0.02, 0.025, z0 + h - 0.02), (175, 190, 200), kit.pattern("noise", 0.2, 0.04))
    return g


def shower(kit: Kit, s: float, h: float = 2.0) -> Geo:
    """A square shower tray with frosted glass on three sides (open at the front right) and a shower head."""
    g = Geo(kit.textures)
    g.box((0, 0, 0), (s, s, 0.06), CERAMIC)
    glass = kit.colour([(190, 205, 212), (200, 210, 205)], 0.02)
    pat = kit.pattern("noise", 0.1, 0.03)
    g.box((0.0, 0.0, 0.06), (0.015, s, h), glass, pat)
    g.box((s - 0.015, 0.0, 0.06), (s, s, h), glass, pat)
    g.box((0.015, s - 0.015, 0.06), (s * 0.5, s, h), glass, pat)
    g.box((0.015, s - 0.03, h - 0.03), (s - 0.015, s - 0.015, h), METAL)
    g.box((s / 2 - 0.015, 0.0, 1.0), (s / 2 + 0.015, 0.03, h - 0.1), METAL)
    g.cylinder(s / 2, 0.12, h - 0.15, h - 0.12, 0.09, METAL, 14)
    return g


def wall_shelf(kit: Kit, w: float, z0: float, things=(ACCENTS + [WHITE])) -> Geo:
    """A shelf board on a wall at height z0 with bottles or jars on it."""
    g = Geo(kit.textures)
    d = 0.2
    g.box((0, 0, z0 - 0.025), (w, d, z0), kit.colour(WOODS + [WHITE, (200, 200, 195)]))
    x = kit.u(0.03, 0.08)
    while x < w - 0.1:
        r = kit.u(0.025, 0.045)
        g.cylinder(x + r, d / 2, z0, z0 + kit.u(0.08, 0.25), r, kit.colour(things), 10)
        x += 2 * r + kit.u(0.03, 0.12)
    return g


def basket(kit: Kit, r: float, h: float) -> Geo:
    g = Geo(kit.textures)
    g.cylinder(
        r, r, 0, h, r, kit.colour([(190, 160, 110), WHITE, (120, 130, 140)]), 16, kit.pattern("stripes", 0.04, 0.05)
    )
    return g
