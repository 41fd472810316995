"""Furnishing, per room type (`FURNISH`): which items go into a bathroom, a living room or an office, and where.

Core items (sofa, desk, bathtub, toilet, sink) are tried first with many candidate placements and raise when
none fits; optional items are skipped where they do not fit. The order of the calls is the order of the
room's random draws.
"""

from __future__ import annotations

import numpy as np

from ..utils import SynthlocError
from .furniture import (
    basket,
    bathtub,
    bookshelf,
    cabinet,
    chair,
    desk,
    filing_cabinet,
    lamp,
    mirror,
    office_chair,
    picture,
    plant,
    radiator,
    rug,
    shower,
    sofa,
    table,
    toilet,
    tv_unit,
    vanity,
    wall_shelf,
    whiteboard,
)
from .palette import WOODS
from .room import WALL_OFF, Item, Room
from .shapes import Geo


def _pictures(room: Room, n: int) -> None:
    kit = room.kit
    for _ in range(n):
        w, h = kit.u(0.4, 1.0), kit.u(0.35, 0.8)
        z0 = kit.u(1.2, min(1.6, room.H - h - 0.3))
        room.place("picture", picture(kit, w, h, z0), room.along_walls(w, n=25, off=0.005))


def _plants(room: Room, n: int) -> None:
    for _ in range(n):
        s = room.kit.u(0.35, 0.6)
        room.place("plant", plant(room.kit, s), room.along_walls(s, n=30, ends=room.kit.chance(0.7)))


def _radiators(room: Room) -> None:
    for o in room.openings:
        if o.kind == "window" and o.z0 > 0.8 and room.kit.chance(0.7):
            w = min(o.u1 - o.u0, room.kit.u(0.6, 1.2))
            u = (o.u0 + o.u1 - w) / 2
            R, t = room.wall_pose(o.wall, u, 0.0)
            room.place("radiator", radiator(room.kit, w, 0.15, o.z0 - 0.2), [(R, t, o.wall)])


def _chairs_around(room: Room, tab: Item, tw: float, td: float, make_chair, per_side: int) -> None:
    cw = 0.45  # chair width (and depth)
    xs = (np.arange(per_side) + 0.5) * tw / per_side - cw / 2
    for x in xs:
        room.place("chair", make_chair(), room.in_frame(tab, x + cw, -0.12, k=2))  # near side, facing +y
        room.place("chair", make_chair(), room.in_frame(tab, x, td + 0.12, k=0))  # far side, facing -y


def furnish_living_room(room: Room) -> None:
    kit = room.kit
    longest = max(room.W, room.D)
    sofa_item = None
    for w in (kit.u(1.8, 2.5), 1.6, 1.3):
        w = min(w, longest - 1.2)
        d, h = kit.u(0.85, 0.95), kit.u(0.78, 0.9)
        walls = sorted(range(4), key=lambda k: -room.length(k))
        sofa_item = room.place("sofa", sofa(kit, w, d, h), room.along_walls(w, walls=walls[:2], n=40))
        if sofa_item is None:
            sofa_item = room.place("sofa", sofa(kit, w, d, h), room.along_walls(w, n=60))
        if sofa_item is not None:
            break
    if sofa_item is None:
        raise SynthlocError(f"living room {room.W:.2f} x {room.D:.2f} m: no wall has room for a sofa")
    sw, sofa_d = sofa_item.local_size()
    sofa_h = float(sofa_item.hi[2])
    ctw, ctd = min(1.1, sw * 0.55), kit.u(0.5, 0.6)
    across = room.length((sofa_item.wall or 0) + 1)  # room extent in front of the sofa
    if across - sofa_d - 0.45 - ctd >= 2.4:  # leave a walkway between coffee table and far wall
        room.place(
            "coffee_table",
            table(kit, ctw, ctd, kit.u(0.38, 0.45), shelf=kit.chance(0.5)),
            room.in_frame(sofa_item, (sw - ctw) / 2, sofa_d + kit.u(0.35, 0.45)),
        )
    pw = min(sw * 0.7, kit.u(0.7, 1.3))
    room.place(
        "picture",
        picture(kit, pw, kit.u(0.4, 0.7), sofa_h + kit.u(0.25, 0.4)),
        room.in_frame(sofa_item, (sw - pw) / 2, 0.005 - WALL_OFF),
    )
    for side_x in [-0.56, sw + 0.06] if kit.chance(0.5) else [sw + 0.06, -0.56]:
        g = table(kit, 0.5, 0.5, kit.u(0.5, 0.6), objects=False)
        z_top = float(g.bounds()[1, 2])
        light = lamp(g, kit, 0.25, 0.25, z_top, kit.u(0.45, 0.6), 0.16)
        it = room.place("side_table", g, room.in_frame(sofa_item, side_x, 0.0))
        if it is not None:
            room.add_lamp_light(it, light)
            break
    if sofa_item.wall is not None:
        centre = (sofa_item.lo[:2] + sofa_item.hi[:2]) / 2
        tw = kit.u(1.2, 1.8)
        room.place(
            "tv_unit",
            tv_unit(kit, tw, kit.u(0.4, 0.5), kit.u(0.45, 0.55)),
            _chain(room.near_wall_point((sofa_item.wall + 2) % 4, tw, centre), room.along_walls(tw, n=30)),
        )
    for _ in range(int(kit.rng.integers(1, 3))):
        w = kit.u(0.8, 0.95)
        room.place("armchair", sofa(kit, w, kit.u(0.8, 0.9), kit.u(0.8, 0.95), n_seats=1), room.along_walls(w, n=40))
    for _ in range(int(kit.rng.integers(1, 3))):
        w = kit.u(0.8, 1.2)
        room.place(
            "bookshelf",
            bookshelf(kit, w, kit.u(0.3, 0.38), kit.u(1.6, min(2.1, room.H - 0.2))),
            room.along_walls(w, n=40),
        )
    if kit.chance(0.6):
        w = kit.u(1.2, 1.8)
        room.place("sideboard", cabinet(kit, w, kit.u(0.4, 0.5), kit.u(0.7, 0.9), n_doors=3), room.along_walls(w, n=30))
    if room.W * room.D > 26 and kit.chance(0.6):
        tw, td = kit.u(1.2, 1.6), kit.u(0.8, 0.9)
        tab = room.place(
            "dining_table", table(kit, tw, td, 0.75), room.free_floor(tw, td, n=60, margin=1.65), margin=1.65
        )
        if tab is not None:
            wood = kit.colour(WOODS)
            _chairs_around(room, tab, tw, td, lambda: chair(kit, 0.45, 0.45, kit.u(0.85, 0.95), wood), 2)
    g = Geo(kit.textures)
    light = lamp(g, kit, 0.2, 0.2, 0.0, kit.u(1.5, 1.7), 0.2)
    it = room.place("floor_lamp", g, room.along_walls(0.4, n=30, ends=True))
    if it is not None:
        room.add_lamp_light(it, light)
    if kit.chance(0.5):
        w = kit.u(0.6, 1.0)
        room.place("wall_shelf", wall_shelf(kit, w, kit.u(1.4, 1.7)), room.along_walls(w, n=30, off=0.005))
    _plants(room, int(kit.rng.integers(1, 4)))
    _radiators(room)
    _pictures(room, int(kit.rng.integers(1, 4)))
    rw, rd = kit.u(1.4, 2.4), kit.u(1.0, 1.7)
    room.place("rug", rug(kit, rw, rd), room.free_floor(rw, rd, n=80))


def furnish_office(room: Room) -> None:
    kit = room.kit
    n_desks = int(np.clip(room.W * room.D // 10, 1, 4))
    placed = 0
    for _ in range(n_desks):
        w, d = kit.u(1.2, 1.6), kit.u(0.7, 0.8)
        it = room.place("desk", desk(kit, w, d, kit.u(0.72, 0.76)), room.along_walls(w, n=50))
        if it is None:
            continue
        placed += 1
        cw = 0.6
        spots = [
            ((w - cw) / 2 + dx, d + dy)
            for dy in (kit.u(0.08, 0.2), 0.06)
            for dx in (kit.u(-0.1, 0.1), 0.0, -0.25, 0.25)
        ]
        room.place(
            "office_chair",
            office_chair(kit, cw, 0.6, kit.u(0.95, 1.1)),
            _chain(*(room.in_frame(it, x, y) for x, y in spots)),
        )
        if kit.chance(0.5):
            room.place(
                "filing_cabinet",
                filing_cabinet(kit, 0.45, 0.6, kit.u(0.6, 0.75)),
                _chain(room.in_frame(it, w + 0.07, 0.0), room.in_frame(it, -0.52, 0.0)),
            )
    if placed == 0:
        raise SynthlocError(f"office {room.W:.2f} x {room.D:.2f} m: no wall has room for a desk")
    for _ in range(int(kit.rng.integers(1, 3))):
        w = kit.u(0.8, 1.2)
        room.place(
            "bookshelf",
            bookshelf(kit, w, kit.u(0.3, 0.4), kit.u(1.8, min(2.2, room.H - 0.2)), binders=kit.chance(0.6)),
            room.along_walls(w, n=40),
        )
    for _ in range(int(kit.rng.integers(0, 3))):
        room.place("filing_cabinet", filing_cabinet(kit, 0.45, 0.6, kit.u(0.7, 1.3)), room.along_walls(0.45, n=30))
    if room.W * room.D > 22 and kit.chance(0.7):
        tw, td = kit.u(1.4, 2.0), kit.u(0.9, 1.1)
        tab = room.place(
            "meeting_table", table(kit, tw, td, 0.74), room.free_floor(tw, td, n=60, margin=1.65), margin=1.65
        )
        if tab is not None:
            _chairs_around(room, tab, tw, td, lambda: chair(kit, 0.45, 0.45, kit.u(0.85, 0.95)), 2)
    w = kit.u(1.2, 1.8)
    room.place("whiteboard", whiteboard(kit, w, kit.u(0.9, 1.1), 0.95), room.along_walls(w, n=30, off=0.005))
    if kit.chance(0.5):
        w = kit.u(1.0, 1.4)
        room.place("cabinet", cabinet(kit, w, 0.45, kit.u(0.75, 0.9), n_doors=2), room.along_walls(w, n=30))
    _plants(room, int(kit.rng.integers(1, 3)))
    _radiators(room)
    _pictures(room, int(kit.rng.integers(0, 3)))
    if kit.chance(0.5):
        rw, rd = kit.u(1.2, 2.0), kit.u(1.0, 1.5)
        room.place("rug", rug(kit, rw, rd), room.free_floor(rw, rd, n=60))


def furnish_bathroom(room: Room) -> None:
    kit = room.kit
    tub = None
    for w in (kit.u(1.5, 1.8), 1.4, 1.2):
        w = min(w, max(room.W, room.D) - 0.3)
        tub = room.place(
            "bathtub",
            bathtub(kit, w, kit.u(0.7, 0.8), kit.u(0.5, 0.58)),
            _chain(room.along_walls(w, n=40, ends=True), room.along_walls(w, n=40)),
        )
        if tub is not None:
            break
    if tub is None:
        raise SynthlocError(f"bathroom {room.W:.2f} x {room.D:.2f} m: no wall has room for a bathtub")
    tw, td = tub.local_size()
    mw = min(0.9, tw - 0.2)
    room.place("bath_mat", rug(kit, mw, 0.5), room.in_frame(tub, (tw - mw) / 2, td + 0.07))
    if room.place("toilet", toilet(kit, 0.42, 0.7), room.along_walls(0.42, n=60)) is None:
        raise SynthlocError(f"bathroom {room.W:.2f} x {room.D:.2f} m: no wall has room for a toilet")
    for i in range(1 if room.W * room.D < 14 else int(kit.rng.integers(1, 3))):
        w = kit.u(0.6, 1.0)
        it = room.place("vanity", vanity(kit, w, kit.u(0.45, 0.55), kit.u(0.8, 0.86)), room.along_walls(w, n=60))
        if it is None:
            if i == 0:
                raise SynthlocError(f"bathroom {room.W:.2f} x {room.D:.2f} m: no wall has room for a sink")
            continue
        m = min(w, kit.u(0.5, 0.8))
        room.place(
            "mirror",
            mirror(kit, m, kit.u(0.6, 0.8), kit.u(1.15, 1.25)),
            room.in_frame(it, (w - m) / 2, 0.005 - WALL_OFF),
        )
    room.place(
        "towel_radiator", radiator(kit, kit.u(0.45, 0.6), 0.3, kit.u(1.2, 1.6)), room.along_walls(0.6, n=30, off=0.0)
    )
    if kit.chance(0.7):
        w = kit.u(0.4, 0.6)
        room.place("cabinet", cabinet(kit, w, 0.35, kit.u(1.4, 1.9), n_doors=1), room.along_walls(w, n=30))
    else:
        w = kit.u(0.5, 0.8)
        g = cabinet(kit, w, 0.22, kit.u(0.5, 0.7), n_doors=2)
        z = kit.u(1.45, 1.6)
        room.place("wall_cabinet", g, room.along_walls(w, n=30, z=z))
    if room.W * room.D > 9 and kit.chance(0.75):
        sz = kit.u(0.8, 1.0)
        room.place("shower", shower(kit, sz), room.along_walls(sz, n=40, ends=True))
    for _ in range(int(kit.rng.integers(1, 3))):
        w = kit.u(0.5, 0.9)
        room.place("wall_shelf", wall_shelf(kit, w, kit.u(1.3, 1.6)), room.along_walls(w, n=30, off=0.005))
    if room.W * room.D > 16:
        w = kit.u(0.8, 1.2)
        room.place("bench", table(kit, w, 0.4, 0.45, objects=False), room.along_walls(w, n=30))
    r = kit.u(0.17, 0.22)
    room.place("laundry_basket", basket(kit, r, kit.u(0.45, 0.6)), room.along_walls(2 * r, n=30, ends=True))
    if kit.chance(0.5):
        _plants(room, 1)
    _radiators(room)
    _pictures(room, int(kit.rng.integers(0, 2)))


def _chain(*gens):
    for g in gens:
        yield from g


FURNISH = {"bathroom": furnish_bathroom, "living_room": furnish_living_room, "office": furnish_office}
