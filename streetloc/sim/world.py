"""The procedural city: layout from params (pure numpy) and its pybullet build.

The city is a square of ``size_m`` with ``streets`` straight streets crossing
it edge to edge: ``ceil(n/2)`` along x and the rest along y, evenly spaced, so
the default is the paper's four streets in a 2×2 grid with four
intersections. Between the streets lie blocks: raised sidewalk slabs (curbs
the LiDAR sees) carrying buildings along the street-facing edges, trees and
street furniture along the curb. The roadway carries parked cars at the curbs
and small obstacles (cones, barrels, barriers) beside the drive lines.

Each street has its own *character*, drawn from the seed: a facade palette, a
building-height band, a tree species and density and its own lamp style, so
that a place is recognisable from its surroundings.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from streetloc.config.params import WorldParams
from streetloc.sensor_models.intensity import REFLECTIVITY, facade_reflectivity

# Window rectangle within one floor × bay cell (fractions: top, bottom, left, right):
# punched windows, wide ribbon windows, tall narrow windows.
WINDOW_STYLES = ((0.3, 0.8, 0.25, 0.75), (0.35, 0.7, 0.05, 0.95), (0.15, 0.85, 0.38, 0.62))

MAX_COMPOUND_SHAPES = 16  # pybullet's limit on shapes per create*ShapeArray call

# Side of the cells that group parts into compound bodies, and the length of the
# street segments a drive loads and unloads as a whole.
CELL_M = 20.0

STREET_NAMES = ("Cedar Avenue", "Harbour Street", "Mill Road", "Station Street",
                "Park Lane", "Queen Street", "Bridge Road", "Garden Row")


@dataclass(frozen=True)
class Street:
    """A straight street; ``s`` runs along ``direction``, ``e`` is to its left."""

    index: int  # 1-based, as the paper's "Street 1..4"
    name: str
    axis: str  # "x": runs along x at y = coord; "y": runs along y at x = coord
    coord: float
    length: float

    @property
    def direction(self) -> np.ndarray:
        return np.array([1.0, 0.0]) if self.axis == "x" else np.array([0.0, 1.0])

    @property
    def left(self) -> np.ndarray:
        return np.array([0.0, 1.0]) if self.axis == "x" else np.array([-1.0, 0.0])

    @property
    def heading(self) -> float:
        """Yaw (rad) of travel in increasing ``s``."""
        return 0.0 if self.axis == "x" else math.pi / 2

    def to_street(self, xy: np.ndarray) -> np.ndarray:
        """World (…, 2) points → (…, 2) street coordinates (s, e)."""
        xy = np.asarray(xy, dtype=float)
        if self.axis == "x":
            return np.stack([xy[..., 0], xy[..., 1] - self.coord], axis=-1)
        return np.stack([xy[..., 1], self.coord - xy[..., 0]], axis=-1)

    def to_world(self, s: float | np.ndarray, e: float | np.ndarray) -> np.ndarray:
        s, e = np.asarray(s, dtype=float), np.asarray(e, dtype=float)
        if self.axis == "x":
            return np.stack([s, self.coord + e], axis=-1)
        return np.stack([self.coord - e, s], axis=-1)


@dataclass(frozen=True)
class Character:
    """What makes a street look like itself."""

    palette: tuple[tuple[float, float, float], ...]
    height_band: tuple[float, float]
    tree_kind: str  # "round" or "conifer"
    tree_density: float
    lamp_height: float
    window_style: int


@dataclass(frozen=True)
class Part:
    """One rigid primitive of the city (a pybullet body)."""

    category: str
    shape: str  # "box" | "cylinder" | "sphere"
    position: tuple[float, float, float]
    size: tuple[float, ...]  # box: half extents; cylinder: (radius, height); sphere: (radius,)
    rgba: tuple[float, float, float, float]
    yaw: float = 0.0
    collide: bool = True
    texture: int = -1  # index into CityLayout.textures, -1 = none


@dataclass(frozen=True)
class FacadeRecipe:
    """What regenerates one facade image bit for bit: the generator's state before its draws."""

    pcg64_state: tuple[int, int, int, int]  # state, increment, has_uint32, uinteger
    color: tuple[float, float, float]
    floors: int
    bays: int
    style: int
    px: int


class FacadeTextures:
    """The city's facade images, a sequence generated on access: a 1 km city holds
    thousands of buildings, and their images (px² × 3 bytes each) were most of its
    memory, while a drive draws only the few near its street."""

    def __init__(self) -> None:
        self._recipes: list[FacadeRecipe] = []

    def add(self, rng: np.random.Generator, color: tuple[float, float, float], floors: int,
            bays: int, style: int, px: int) -> int:
        """Record the next facade and advance ``rng`` past its draws; returns its index."""
        st = rng.bit_generator.state
        self._recipes.append(FacadeRecipe((st["state"]["state"], st["state"]["inc"], st["has_uint32"],
                                           st["uinteger"]), color, floors, bays, style, px))
        _skip_facade_draws(rng, floors, bays, px)
        return len(self._recipes) - 1

    def __len__(self) -> int:
        return len(self._recipes)

    def __getitem__(self, index: int) -> np.ndarray:
        r = self._recipes[index]
        bit_gen = np.random.PCG64()
        state, inc, has_uint32, uinteger = r.pcg64_state
        bit_gen.state = {"bit_generator": "PCG64", "state": {"state": state, "inc": inc},
                         "has_uint32": has_uint32, "uinteger": uinteger}
        return facade_texture(np.random.Generator(bit_gen), r.color, r.floors, r.bays, r.style, r.px)

    def __iter__(self) -> Iterator[np.ndarray]:
        return (self[i] for i in range(len(self)))

    def glazed_share(self, index: int) -> float:
        """The share of a facade image that is window glass (``facade_texture``'s grid; the
        ground-floor band, where the style has one, covers the bottom floor's windows)."""
        r = self._recipes[index]
        fy0, fy1, fx0, fx1 = WINDOW_STYLES[r.style]
        floors = max(r.floors, 1)
        glazed_floors = floors if r.style == 1 else floors - 1
        return (fy1 - fy0) * (fx1 - fx0) * glazed_floors / floors


@dataclass
class CityLayout:
    size: float
    streets: list[Street]
    characters: list[Character]
    parts: list[Part] = field(default_factory=list)
    textures: FacadeTextures = field(default_factory=FacadeTextures)


def street_name(index: int) -> str:
    """The 1-based street's name: the named streets first, then numbered ones."""
    return STREET_NAMES[index - 1] if index <= len(STREET_NAMES) else f"Street {index}"


def street_grid(p: WorldParams) -> list[Street]:
    """``streets_x`` (default: half, rounded up) evenly spaced streets along x, the rest along y,
    each the city's full length: an N × M grid."""
    n_x = p.streets_x or math.ceil(p.streets / 2)
    n_y = p.streets - n_x
    streets: list[Street] = []
    for k in range(n_x):
        streets.append(Street(len(streets) + 1, street_name(len(streets) + 1), "x",
                              p.size_m * (k + 1) / (n_x + 1), p.size_m))
    for k in range(n_y):
        streets.append(Street(len(streets) + 1, street_name(len(streets) + 1), "y",
                              p.size_m * (k + 1) / (n_y + 1), p.size_m))
    return streets


def _character(rng: np.random.Generator, p: WorldParams) -> Character:
    base_hue = rng.uniform(0, 180)
    palette = []
    for _ in range(3):
        hue = (base_hue + rng.uniform(-18, 18)) % 180
        hsv = np.array([[[hue, rng.uniform(40, 170), rng.uniform(120, 235)]]], dtype=np.uint8)
        r, g, b = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0] / 255.0
        palette.append((float(r), float(g), float(b)))
    lo, hi = p.building_height_m
    a, b = np.sort(rng.uniform(lo, hi, 2))
    if b - a < 0.25 * (hi - lo):
        b = min(hi, a + 0.25 * (hi - lo))
    return Character(tuple(palette), (float(a), float(b)),
                     str(rng.choice(["round", "conifer"])), float(rng.uniform(0.5, 1.5)),
                     float(rng.uniform(3.5, 6.0)), int(rng.integers(0, 3)))


def facade_texture(rng: np.random.Generator, color: tuple[float, float, float],
                   floors: int, bays: int, style: int, px: int) -> np.ndarray:
    """A facade image (RGB uint8): wall colour, window grid, optional storefront band."""
    img = np.empty((px, px, 3), np.float64)
    img[:] = color
    img *= 1.0 + rng.normal(0, 0.03, (px, px, 1))  # weathering
    fh, bw = px / max(floors, 1), px / max(bays, 1)
    glass = np.array([0.18, 0.24, 0.32]) + rng.uniform(-0.05, 0.08, 3)
    for f in range(floors):
        for b in range(bays):
            lit = rng.random() < 0.25
            win = glass * (2.2 if lit else 1.0)
            fy0, fy1, fx0, fx1 = WINDOW_STYLES[style]
            y0, y1, x0, x1 = (f + fy0) * fh, (f + fy1) * fh, (b + fx0) * bw, (b + fx1) * bw
            img[int(y0):int(y1), int(x0):int(x1)] = win
    if style != 1:
        img[int(px - fh):, :] = np.array(color) * 0.55  # ground-floor band
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def _skip_facade_draws(rng: np.random.Generator, floors: int, bays: int, px: int) -> None:
    """Consume exactly the draws ``facade_texture`` makes, in its order, without the image:
    the layout after a facade must not depend on whether its image is ever made."""
    rng.standard_normal(px * px)  # weathering (normal() draws as standard_normal does)
    rng.random(3)  # glass tint (uniform() draws one double each)
    rng.random(max(floors, 0) * max(bays, 0))  # lit windows


def _along(rng: np.random.Generator, start: float, end: float, per_100m: float,
           min_gap: float) -> list[float]:
    """Random positions in [start, end] with roughly ``per_100m`` density, ≥ min_gap apart."""
    out: list[float] = []
    s = start + rng.uniform(0, min_gap)
    mean_gap = max(100.0 / per_100m, min_gap) if per_100m > 0 else float("inf")
    while s <= end:
        out.append(float(s))
        s += min_gap + rng.exponential(max(mean_gap - min_gap, 1e-6))
    return out


def generate_city(p: WorldParams) -> CityLayout:
    """The city for ``p``: the same params give the identical layout."""
    root = np.random.SeedSequence(p.seed)
    street_seq, block_seq = root.spawn(2)
    streets = street_grid(p)
    chars = [_character(np.random.default_rng(s), p) for s in street_seq.spawn(len(streets))]
    city = CityLayout(p.size_m, streets, chars)
    hw = p.road_width_m / 2
    cross_x = sorted(s.coord for s in streets if s.axis == "y")
    cross_y = sorted(s.coord for s in streets if s.axis == "x")

    def intervals(cuts: list[float]) -> list[tuple[float, float]]:
        edges = [0.0] + [v for c in cuts for v in (c - hw, c + hw)] + [p.size_m]
        return [(edges[i], edges[i + 1]) for i in range(0, len(edges), 2)]

    rngs = iter(np.random.default_rng(s) for s in block_seq.spawn(10_000))
    street_by_edge = {("x", round(s.coord, 6)): s for s in streets if s.axis == "x"}
    street_by_edge.update({("y", round(s.coord, 6)): s for s in streets if s.axis == "y"})
    ch = p.curb_height_m
    # Ground: a visual asphalt sheet and a collision plane (added in build).

    for (x0, x1) in intervals(cross_x):
        for (y0, y1) in intervals(cross_y):
            rng = next(rngs)
            city.parts.append(Part("sidewalk", "box", ((x0 + x1) / 2, (y0 + y1) / 2, ch / 2),
                                   ((x1 - x0) / 2, (y1 - y0) / 2, ch / 2), (0.62, 0.61, 0.58, 1)))
            # Each block edge that faces a street: (street, edge line, inward normal).
            edges = []
            for yy, inward in ((y0, 1.0), (y1, -1.0)):
                st = street_by_edge.get(("x", round(yy - inward * hw, 6)))
                if st is not None:
                    edges.append((st, "x", yy, inward, x0, x1))
            for xx, inward in ((x0, 1.0), (x1, -1.0)):
                st = street_by_edge.get(("y", round(xx - inward * hw, 6)))
                if st is not None:
                    edges.append((st, "y", xx, inward, y0, y1))
            depth_max = min(12.0, 0.45 * min(x1 - x0, y1 - y0) - p.sidewalk_width_m)
            # A corner where two street-facing edges meet belongs to one of them
            # (drawn at random), so both streets get buildings up to the corner.
            owner = {c: ("x" if rng.random() < 0.5 else "y") for c in
                     ((0, 0), (0, 1), (1, 0), (1, 1))}
            axes = {e[1] for e in edges}
            for st, axis, line, inward, a0, a1 in edges:
                side = 0 if inward > 0 else 1
                ends = [(0, side), (1, side)] if axis == "x" else [(side, 0), (side, 1)]
                cuts = [0.0 if len(axes) == 1 or owner[c] == axis else depth_max + 0.5
                        for c in ends]
                _block_edge(city, rng, p, chars[st.index - 1], axis, line, inward,
                            a0 + cuts[0], a1 - cuts[1], depth_max, ch)
    for st in streets:
        _roadway(city, next(rngs), p, st, [c for c in (cross_x if st.axis == "x" else cross_y)])
    return city


def _block_edge(city: CityLayout, rng: np.random.Generator, p: WorldParams, chr_: Character,
                axis: str, line: float, inward: float, a0: float, a1: float,
                depth_max: float, ch: float) -> None:
    """Buildings, trees and furniture along one street-facing block edge."""
    sw = p.sidewalk_width_m
    margin = sw

    def place(along: float, across: float) -> tuple[float, float]:
        return (along, line + inward * across) if axis == "x" else (line + inward * across, along)

    # Buildings: a row of varied footprints set back by the sidewalk.
    a = a0 + margin
    while a < a1 - margin - 4.0:
        width = min(rng.uniform(5.0, max(6.0, 200.0 / p.buildings_per_100m - 5.0)), a1 - margin - a)
        if width < 4.0:
            break
        depth = rng.uniform(0.5, 1.0) * depth_max
        height = rng.uniform(*chr_.height_band)
        color = chr_.palette[int(rng.integers(len(chr_.palette)))]
        floors, bays = max(1, round(height / 3.2)), max(1, round(width / 3.0))
        texture = city.textures.add(rng, color, floors, bays, chr_.window_style, p.texture_px)
        cx, cy = place(a + width / 2, sw + depth / 2)
        half = (width / 2, depth / 2) if axis == "x" else (depth / 2, width / 2)
        city.parts.append(Part("building", "box", (cx, cy, ch + height / 2),
                               (half[0], half[1], height / 2), (1, 1, 1, 1), texture=texture))
        a += width + rng.uniform(0.5, 2.5)
    # Trees along the curb.
    for s in _along(rng, a0 + 2.0, a1 - 2.0, p.trees_per_100m * chr_.tree_density, 6.0):
        cx, cy = place(s, 1.0)
        trunk_h = rng.uniform(1.8, 3.0)
        green = (0.12 + rng.uniform(0, 0.1), 0.35 + rng.uniform(0, 0.2), 0.1, 1.0)
        city.parts.append(Part("tree_trunk", "cylinder", (cx, cy, ch + trunk_h / 2),
                               (0.15, trunk_h), (0.36, 0.25, 0.14, 1)))
        if chr_.tree_kind == "round":
            r = rng.uniform(1.0, 1.8)
            city.parts.append(Part("tree_crown", "sphere", (cx, cy, ch + trunk_h + r * 0.8), (r,), green))
        else:
            r, h = rng.uniform(0.8, 1.3), rng.uniform(3.0, 5.0)
            city.parts.append(Part("tree_crown", "cylinder", (cx, cy, ch + trunk_h + h / 2 - 0.3),
                                   (r, h), (green[0] * 0.7, green[1] * 0.8, 0.12, 1)))
    # Street furniture on the sidewalk: lamps, benches, bins.
    for s in _along(rng, a0 + 1.5, a1 - 1.5, p.furniture_per_100m, 3.0):
        kind = rng.choice(["lamp", "bench", "bin"], p=[0.4, 0.3, 0.3])
        if kind == "lamp":
            cx, cy = place(s, 0.5)
            city.parts.append(Part("lamp", "cylinder", (cx, cy, ch + chr_.lamp_height / 2),
                                   (0.07, chr_.lamp_height), (0.2, 0.2, 0.22, 1)))
        elif kind == "bench":
            cx, cy = place(s, sw - 0.6)
            half = (0.9, 0.25) if axis == "x" else (0.25, 0.9)
            city.parts.append(Part("bench", "box", (cx, cy, ch + 0.25), (half[0], half[1], 0.25),
                                   (0.45, 0.3, 0.18, 1)))
        else:
            cx, cy = place(s, 0.6)
            city.parts.append(Part("bin", "cylinder", (cx, cy, ch + 0.45), (0.3, 0.9),
                                   (0.1, 0.35, 0.15, 1)))


def _roadway(city: CityLayout, rng: np.random.Generator, p: WorldParams, st: Street,
             crossings: list[float]) -> None:
    """Parked cars at both curbs and small obstacles beside the drive lines."""
    hw = p.road_width_m / 2
    clear = [(c - hw - 4.0, c + hw + 4.0) for c in crossings] + [(-1, 5.0), (st.length - 5.0, st.length + 1)]

    def free(s: float, half: float, taken: list[tuple[float, float]]) -> bool:
        return all(s + half < lo or s - half > hi for lo, hi in taken)

    # Centre line marking (visual only), broken at the intersections.
    edges = [0.0] + [v for c in crossings for v in (c - hw, c + hw)] + [st.length]
    for i in range(0, len(edges), 2):
        s0, s1 = edges[i], edges[i + 1]
        (cx, cy), = st.to_world([(s0 + s1) / 2], [0.0])
        half = ((s1 - s0) / 2, 0.06) if st.axis == "x" else (0.06, (s1 - s0) / 2)
        city.parts.append(Part("marking", "box", (cx, cy, 0.001), (half[0], half[1], 0.001),
                               (0.9, 0.85, 0.3, 1), collide=False))
    for side in (-1.0, 1.0):
        for s in _along(rng, 6.0, st.length - 6.0, p.parked_cars_per_100m, 7.0):
            if not free(s, 2.4, clear):
                continue
            e = side * (hw - 1.15)
            (cx, cy), = st.to_world([s], [e])
            length, width = rng.uniform(3.8, 4.8), rng.uniform(1.7, 1.9)
            half = (length / 2, width / 2) if st.axis == "x" else (width / 2, length / 2)
            color = tuple(float(v) for v in rng.uniform(0.1, 0.9, 3)) + (1.0,)
            city.parts.append(Part("car", "box", (cx, cy, 0.55), (half[0], half[1], 0.4), color))
            cab = (half[0] * (0.55 if st.axis == "x" else 0.9), half[1] * (0.9 if st.axis == "x" else 0.55))
            city.parts.append(Part("car", "box", (cx, cy, 1.22), (cab[0], cab[1], 0.27),
                                   (0.15, 0.18, 0.22, 1)))
    # Obstacles may stand beside a parked car: the drive lines pass between them.
    taken = [(c - hw - 2.0, c + hw + 2.0) for c in crossings]
    for s in _along(rng, 8.0, st.length - 8.0, p.roadway_obstacles_per_100m, 9.0):
        if not free(s, 1.0, taken):
            continue
        taken.append((s - 4.5, s + 4.5))
        e = float(rng.choice(p.roadway_obstacle_lateral_m))
        (cx, cy), = st.to_world([s], [e])
        kind = rng.choice(["cone", "barrel", "barrier"])
        if kind == "cone":
            city.parts.append(Part("obstacle", "cylinder", (cx, cy, 0.35), (0.2, 0.7), (0.95, 0.4, 0.05, 1)))
        elif kind == "barrel":
            city.parts.append(Part("obstacle", "cylinder", (cx, cy, 0.45), (0.28, 0.9), (0.85, 0.3, 0.1, 1)))
        else:
            half = (0.6, 0.15) if st.axis == "x" else (0.15, 0.6)
            city.parts.append(Part("obstacle", "box", (cx, cy, 0.5), (half[0], half[1], 0.5),
                                   (0.9, 0.9, 0.9, 1)))


def write_textures(layout: CityLayout, folder: Path, indices: list[int] | None = None) -> list[Path]:
    """Facade textures (all, or those at ``indices``) as PNG files (pybullet loads textures
    from files)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(len(layout.textures)) if indices is None else indices:
        tex = layout.textures[i]
        path = folder / f"facade_{i:04d}.png"
        cv2.imwrite(str(path), cv2.cvtColor(tex, cv2.COLOR_RGB2BGR))
        paths.append(path)
    return paths


def _along_reach(parts: list[Part], street: Street) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each part's arc length along ``street``, offset across it, and horizontal reach (a box's
    half-diagonal, a round part's radius): no point of a part lies farther than its reach
    from its centre in plan view."""
    pos = np.array([p.position[:2] for p in parts], dtype=float).reshape(-1, 2)
    reach = np.array([math.hypot(*p.size[:2]) if p.shape == "box" else p.size[0] for p in parts],
                     dtype=float)
    along, across = (pos[:, 0], pos[:, 1]) if street.axis == "x" else (pos[:, 1], pos[:, 0])
    return along, across, reach


def parts_near(layout: CityLayout, street: Street, margin_m: float) -> list[Part]:
    """The parts that reach within ``margin_m`` of the street's centreline (a corridor
    as wide as the sensors see): a drive needs no more of the city, so the bodies
    built per street stay as many as a street's length needs, however big the city."""
    pos = np.array([p.position[:2] for p in layout.parts]).reshape(-1, 2)
    reach = np.array([max(p.size[:2]) if p.shape == "box" else p.size[0] for p in layout.parts])
    if street.axis == "x":
        along, across = pos[:, 0], pos[:, 1]
    else:
        along, across = pos[:, 1], pos[:, 0]
    # A box's half-diagonal bounds its reach in any direction.
    reach = reach * math.sqrt(2)
    near = (np.abs(across - street.coord) <= margin_m + reach) & (along >= -margin_m - reach) & (
        along <= street.length + margin_m + reach)
    return [p for p, keep in zip(layout.parts, near) if keep]


def build_ground(client: int, layout: CityLayout) -> int:
    """The ground: a collision plane drawn as an asphalt sheet (a body with no visual
    shape would be drawn with pybullet's default checker texture)."""
    import pybullet as pb

    plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
    half = layout.size * 1.5
    sheet = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[half, half, 0.005],
                                 visualFramePosition=[layout.size / 2, layout.size / 2, -0.005],
                                 rgbaColor=[0.23, 0.23, 0.25, 1], physicsClientId=client)
    return pb.createMultiBody(0, plane, sheet, [0, 0, 0], physicsClientId=client)


def part_reflectivity(layout: CityLayout, part: Part) -> float:
    """The LiDAR reflectivity of a part's surface (:mod:`streetloc.sensor_models.intensity`)."""
    if part.category == "building" and part.texture >= 0:
        return facade_reflectivity(layout.textures.glazed_share(part.texture))
    return REFLECTIVITY[part.category]


def build_parts(client: int, layout: CityLayout, parts: list[Part], texture_dir: Path,
                texture_ids: dict[int, int], reflectivity: dict[int, float] | None = None
                ) -> dict[str, list[int]]:
    """Create the bodies of ``parts`` in a pybullet client; returns body ids per category.

    Facade textures not yet in ``texture_ids`` (layout texture index → pybullet texture id)
    are generated, loaded and added to it; pybullet cannot unload a texture, so a body
    built again reuses the loaded one. ``reflectivity`` (body id → the LiDAR reflectivity
    of its surface) gets an entry per body created: a compound body holds one category."""
    import pybullet as pb

    for i in sorted({p.texture for p in parts if p.texture >= 0} - texture_ids.keys()):
        path, = write_textures(layout, texture_dir, [i])
        texture_ids[i] = pb.loadTexture(str(path), physicsClientId=client)
        path.unlink()  # pybullet holds the image; the file only carried it there
    bodies: dict[str, list[int]] = {}
    # Untextured parts are merged into compound static bodies of up to
    # MAX_COMPOUND_SHAPES parts (pybullet's limit), each with the compound
    # collision shape of its solid parts and the compound visual of all its
    # parts: Bullet's per-step cost grows with the number of bodies (measured in
    # benchmarks/bench_world_build.py). A body with a collider but no visual
    # would be drawn a second time from its collider, so the two always travel
    # together. Textured buildings keep a body each: a texture applies to a body.
    kinds = {"box": pb.GEOM_BOX, "cylinder": pb.GEOM_CYLINDER, "sphere": pb.GEOM_SPHERE}

    def shape_args(group: list[Part]) -> dict:
        return {"shapeTypes": [kinds[p.shape] for p in group],
                "radii": [p.size[0] if p.shape != "box" else 0.0 for p in group],
                "halfExtents": [list(p.size) if p.shape == "box" else [0.0, 0.0, 0.0] for p in group],
                "lengths": [p.size[1] if p.shape == "cylinder" else 0.0 for p in group]}

    def frames(group: list[Part], kind: str) -> dict:
        return {f"{kind}FramePositions": [list(p.position) for p in group],
                f"{kind}FrameOrientations": [pb.getQuaternionFromEuler([0, 0, p.yaw]) for p in group]}

    def cell(part: Part) -> tuple[float, float]:
        return part.position[0] // CELL_M, part.position[1] // CELL_M

    # One category per compound body: a ray's hit names a body, not the shape within it, and
    # the body must tell the hit's material.
    plain = sorted((p for p in parts if p.texture < 0), key=lambda p: (p.category, cell(p)))
    runs = [list(same) for _, same in itertools.groupby(plain, key=lambda p: p.category)]
    groups = [run[i:i + MAX_COMPOUND_SHAPES] for run in runs for i in range(0, len(run), MAX_COMPOUND_SHAPES)]
    for group in groups:
        solid = [p for p in group if p.collide]
        col = pb.createCollisionShapeArray(**shape_args(solid), **frames(solid, "collision"),
                                           physicsClientId=client) if solid else -1
        vis = pb.createVisualShapeArray(**shape_args(group), **frames(group, "visual"),
                                        rgbaColors=[list(p.rgba) for p in group], physicsClientId=client)
        body = pb.createMultiBody(0, col, vis, [0, 0, 0], physicsClientId=client)
        bodies.setdefault(group[0].category, []).append(body)
        if reflectivity is not None:
            reflectivity[body] = REFLECTIVITY[group[0].category]
    for part in parts:
        if part.texture < 0:
            continue
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=part.size, physicsClientId=client)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=part.size, rgbaColor=part.rgba,
                                   physicsClientId=client)
        body = pb.createMultiBody(0, col, vis, part.position,
                                  pb.getQuaternionFromEuler([0, 0, part.yaw]), physicsClientId=client)
        pb.changeVisualShape(body, -1, textureUniqueId=texture_ids[part.texture], physicsClientId=client)
        bodies.setdefault(part.category, []).append(body)
        if reflectivity is not None:
            reflectivity[body] = part_reflectivity(layout, part)
    return bodies


def build_city(client: int, layout: CityLayout, texture_dir: Path,
               parts: list[Part] | None = None, reflectivity: dict[int, float] | None = None
               ) -> dict[str, list[int]]:
    """Create the ground and the layout's bodies (or only ``parts`` of it) in a pybullet
    client; returns body ids per category ("ground" holds the ground). ``reflectivity`` as
    in :func:`build_parts`, the ground included."""
    ground = build_ground(client, layout)
    if reflectivity is not None:
        reflectivity[ground] = REFLECTIVITY["ground"]
    bodies = build_parts(client, layout, layout.parts if parts is None else parts, texture_dir, {},
                         reflectivity)
    return {"ground": [ground], **bodies}


def camera_reach_m(far_m: float, hfov_deg: float, vfov_deg: float) -> float:
    """The farthest a point the camera draws can be from it: the far plane cuts depth along
    the optical axis, so the frustum's corners reach past ``far_m``."""
    return far_m * math.sqrt(1.0 + math.tan(math.radians(hfov_deg) / 2) ** 2
                             + math.tan(math.radians(vfov_deg) / 2) ** 2)


class StreetCorridor:
    """A street's corridor parts, streamed into a pybullet client as a robot drives it.

    The parts are split by the arc length of their centres into CELL_M segments. While
    the robot's arc length lies in the cell [k, k + 1) × CELL_M, exactly the segments
    whose span along the street (their parts' extents) comes within ``reach_m`` of
    [k × CELL_M − slack_m, (k + 1) × CELL_M + slack_m] are loaded, where ``slack_m``
    bounds how far a sensor sits from the robot's base along the street. So every part a
    sensor can reach from any pose in that cell is loaded, and which bodies exist is a
    function of the cell alone: when the cell changes, segments are unloaded, then
    loaded, each in ascending order.
    """

    def __init__(self, client: int, layout: CityLayout, street: Street, parts: list[Part],
                 texture_dir: Path, reach_m: float, slack_m: float,
                 reflectivity: dict[int, float] | None = None) -> None:
        self.client, self.layout, self.street = client, layout, street
        # body id → reflectivity, kept current as segments load and unload (pybullet reuses
        # the ids of removed bodies)
        self.reflectivity = {} if reflectivity is None else reflectivity
        self.texture_dir, self.reach_m, self.slack_m = texture_dir, reach_m, slack_m
        along, _, reach = _along_reach(parts, street)
        segment = np.floor(along / CELL_M).astype(np.int64)
        order = np.argsort(segment, kind="stable")
        self.segment_ids, first = np.unique(segment[order], return_index=True)
        self._parts = [parts[i] for i in order]
        self._bounds = np.append(first, len(parts))
        lo, hi = along[order] - reach[order], along[order] + reach[order]
        self.segment_lo = np.minimum.reduceat(lo, first) if len(parts) else np.empty(0)
        self.segment_hi = np.maximum.reduceat(hi, first) if len(parts) else np.empty(0)
        self.texture_ids: dict[int, int] = {}
        self.loaded: dict[int, list[int]] = {}  # segment id → its body ids
        self.cell: int | None = None
        self.peak_bodies = 0

    def segment_parts(self, segment_id: int) -> list[Part]:
        k = int(np.searchsorted(self.segment_ids, segment_id))
        return self._parts[self._bounds[k]:self._bounds[k + 1]]

    def segments_for_cell(self, cell: int) -> list[int]:
        """The segments that must be loaded while the robot is in ``cell``, ascending."""
        s0 = cell * CELL_M - self.slack_m - self.reach_m
        s1 = (cell + 1) * CELL_M + self.slack_m + self.reach_m
        keep = (self.segment_hi >= s0) & (self.segment_lo <= s1)
        return [int(k) for k in self.segment_ids[keep]]

    def advance(self, s: float) -> None:
        """Follow the robot to arc length ``s`` (cheap unless it enters another cell)."""
        import pybullet as pb

        cell = math.floor(s / CELL_M)
        if cell == self.cell:
            return
        self.cell = cell
        wanted = self.segments_for_cell(cell)
        for k in sorted(self.loaded.keys() - set(wanted)):
            for body in self.loaded.pop(k):
                pb.removeBody(body, physicsClientId=self.client)
                del self.reflectivity[body]
        for k in wanted:
            if k not in self.loaded:
                bodies = build_parts(self.client, self.layout, self.segment_parts(k), self.texture_dir,
                                     self.texture_ids, self.reflectivity)
                self.loaded[k] = [b for ids in bodies.values() for b in ids]
        self.peak_bodies = max(self.peak_bodies, self.body_count)

    @property
    def body_count(self) -> int:
        return sum(len(ids) for ids in self.loaded.values())

    def loaded_parts(self) -> list[Part]:
        return [p for k in sorted(self.loaded) for p in self.segment_parts(k)]
