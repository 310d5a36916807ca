"""Rejection sampling of a free spot for one bounding disc among placed ones (``-v0`` clutter).

``find_disc_spot`` makes exactly the draws, in exactly the order, of the scalar loop it
replaced (kept as ``find_disc_spot_scalar``, the reference and the fallback), so every seed
lays out the same scene; it reads the draws ahead (``DrawReadAhead``) and tests the tries of a
chunk against the placed discs at once. Scanned objects' discs often cannot all fit, and a
reset then spends most of its placement time on hopeless tries: ~6× cheaper each here.
When one placed disc alone covers every centre the workspace allows, no try can succeed and
the search only advances the generator past the tries' draws (``_covering_disc``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.draw_read_ahead import DrawReadAhead, Mark, supports

Disc = tuple[float, float, float]  # x, y, radius (m)
Spot = tuple[float, float, float]  # x, y, yaw
TOUCH_SLACK = 0.005  # m: a touching neighbour lands up to this far from its anchor's disc
# Distances this close to a radius sum are decided by math.hypot itself (the vectorised
# estimate is within a few ulp, ~1e-16 m, of it).
_EXACT_BAND = 1e-12
_CHUNKS = (8, 32)  # tries tested together; then the rest of max_tries at once
# Hopeless only when the farthest allowed centre is this much inside a disc's clearance: the
# tries' rounding (~1e-16 m) cannot take one out of it.
_COVER_MARGIN = 1e-9
# With one disc placed, a try draws yaw, the touching test and two values: 4 words either way
# (integers(1) for the anchor draws nothing), so no 32-bit half is ever buffered.
_WORDS_PER_TRY_ONE_PLACED = 4


def find_disc_spot_scalar(
    rng: np.random.Generator,
    placed: Sequence[Disc],
    radius: float,
    touching_probability: float,
    arena: ArenaConfig,
    max_tries: int,
) -> Spot | None:
    """A spot for a disc of ``radius`` inside the workspace, clear of ``placed`` (None after
    ``max_tries``); with ``touching_probability`` a try starts next to a placed disc."""
    cx, cy = arena.workspace_center
    hx, hy = arena.workspace_half_size
    for _ in range(max_tries):
        yaw = rng.uniform(-math.pi, math.pi)
        if placed and rng.random() < touching_probability:
            ax, ay, ar = placed[int(rng.integers(len(placed)))]
            direction = rng.uniform(-math.pi, math.pi)
            distance = ar + radius + rng.uniform(0.0, TOUCH_SLACK)
            x = ax + distance * math.cos(direction)
            y = ay + distance * math.sin(direction)
        else:
            x = rng.uniform(cx - hx + radius, cx + hx - radius)
            y = rng.uniform(cy - hy + radius, cy + hy - radius)
        if abs(x - cx) > hx - radius or abs(y - cy) > hy - radius:
            continue
        if all(math.hypot(x - px, y - py) >= pr + radius for px, py, pr in placed):
            return x, y, yaw
    return None


def find_disc_spot(
    rng: np.random.Generator,
    placed: Sequence[Disc],
    radius: float,
    touching_probability: float,
    arena: ArenaConfig,
    max_tries: int,
) -> Spot | None:
    """``find_disc_spot_scalar``'s result and generator state, faster."""
    if not supports(rng):
        return find_disc_spot_scalar(rng, placed, radius, touching_probability, arena, max_tries)
    cx, cy = arena.workspace_center
    hx, hy = arena.workspace_half_size
    # The scalar loop's expressions, evaluated in the same order (bit-identical values).
    x_low, x_high = cx - hx + radius, cx + hx - radius
    y_low, y_high = cy - hy + radius, cy + hy - radius
    x_span, y_span, turn = x_high - x_low, y_high - y_low, math.pi - -math.pi
    reach = np.array([ar + radius for _, _, ar in placed])
    placed_x = np.array([p[0] for p in placed])
    placed_y = np.array([p[1] for p in placed])
    clearance = np.array([p[2] + radius for p in placed])
    bounds = (cx, cy, hx - radius, hy - radius)
    draws = DrawReadAhead(rng)
    mark = draws.position
    if max_tries > 0 and _covering_disc(placed, radius, x_low, x_high, y_low, y_high):
        if len(placed) == 1:
            used, has_uint32, uinteger = mark
            draws.commit((used + _WORDS_PER_TRY_ONE_PLACED * max_tries, has_uint32, uinteger))
        else:  # the words a try draws depend on the draws: walk them, place nothing
            draws.commit(
                _chunk_draws(draws, mark, max_tries, len(placed), touching_probability)[-1][-1]
            )
        return None
    tried, chunk_index = 0, 0
    while tried < max_tries:
        size = _CHUNKS[chunk_index] if chunk_index < len(_CHUNKS) else max_tries
        size = min(size, max_tries - tried)
        chunk_index += 1
        tries = _chunk_draws(draws, mark, size, len(placed), touching_probability)
        marks = tries[-1]
        mark = marks[-1]
        tried += size
        starts, values_at = tries[0], tries[1]
        doubles = draws.double_array
        yaw = -math.pi + turn * doubles[starts]
        x = x_low + x_span * doubles[values_at]  # touching tries: overwritten below
        y = y_low + y_span * doubles[values_at + 1]
        _place_touching(x, y, doubles, tries, placed_x, placed_y, reach)
        first = _first_free(x, y, placed_x, placed_y, clearance, bounds)
        if first is not None:
            draws.commit(marks[first])
            return float(x[first]), float(y[first]), float(yaw[first])
    draws.commit(mark)
    return None


def _covering_disc(
    placed: Sequence[Disc],
    radius: float,
    x_low: float,
    x_high: float,
    y_low: float,
    y_high: float,
) -> bool:
    """Whether some placed disc keeps every centre of the rectangle [x_low, x_high] ×
    [y_low, y_high] (where a try's centre must lie) closer than its clearance: no try, random
    or touching, can then be free. The farthest point of a rectangle from a disc's centre is a
    corner."""
    for px, py, pr in placed:
        farthest = max(math.hypot(x - px, y - py) for x in (x_low, x_high) for y in (y_low, y_high))
        if farthest < pr + radius - _COVER_MARGIN:
            return True
    return False


def _chunk_draws(draws: DrawReadAhead, mark: Mark, size: int, count: int, touching: float):
    """Where each of ``size`` tries reads its draws: its yaw's word, the word of its next two
    values (x, y; or direction, slack of a touching try), its anchor (-1: not touching) and
    the mark after it. Only these positions are sequential; the values are vectorised."""
    draws.ensure(mark[0] + 5 * size + 2)
    doubles, words = draws.doubles, draws.words
    used, has_uint32, uinteger = mark
    starts, values_at, anchors, marks = [], [], [], []
    for _ in range(size):
        starts.append(used)
        if count and doubles[used + 1] < touching:
            if count == 1:
                k, at = 0, used + 2  # NumPy draws nothing for integers(1)
            elif has_uint32:
                scaled = uinteger * count
                k, at, has_uint32 = scaled >> 32, used + 2, False
            else:
                word = words[used + 2]
                scaled = (word & 0xFFFFFFFF) * count
                k, at, has_uint32, uinteger = scaled >> 32, used + 3, True, word >> 32
            if count > 1 and scaled & 0xFFFFFFFF < count:  # Lemire may redraw: exactly
                # Redraw from the state before: the buffered half was used iff no word was.
                before = (used + 2, at == used + 2, uinteger)
                k, (at, has_uint32, uinteger) = draws.integers_at(count, before)
                draws.ensure(at + 2)
            anchors.append(k)
        else:
            at = used + 2 if count else used + 1
            anchors.append(-1)
        values_at.append(at)
        used = at + 2
        marks.append((used, has_uint32, uinteger))
    return np.array(starts), np.array(values_at), np.array(anchors), marks


def _place_touching(x, y, doubles: np.ndarray, tries, placed_x, placed_y, reach) -> None:
    """Overwrite ``x``, ``y`` of the touching tries: next to their anchor disc."""
    _, values_at, anchors, _ = tries
    touching = np.flatnonzero(anchors >= 0)
    if not len(touching):
        return
    k, at = anchors[touching], values_at[touching]
    direction = -math.pi + (math.pi - -math.pi) * doubles[at]
    distance = reach[k] + (0.0 + TOUCH_SLACK * doubles[at + 1])
    # math.cos/sin as the scalar loop (NumPy's SIMD versions may differ in the last ulp).
    cos = np.array([math.cos(v) for v in direction.tolist()])
    sin = np.array([math.sin(v) for v in direction.tolist()])
    x[touching] = placed_x[k] + distance * cos
    y[touching] = placed_y[k] + distance * sin


def _first_free(
    x: np.ndarray,
    y: np.ndarray,
    placed_x: np.ndarray,
    placed_y: np.ndarray,
    clearance: np.ndarray,
    bounds: tuple[float, float, float, float],
) -> int | None:
    """Index of the first spot inside ``bounds`` (cx, cy, half x, half y) and clear of every
    placed disc, decided exactly as the scalar loop decides it."""
    cx, cy, bound_x, bound_y = bounds
    inside = (np.abs(x - cx) <= bound_x) & (np.abs(y - cy) <= bound_y)
    if not len(clearance):
        free = inside
    else:
        dx = x[:, None] - placed_x
        dy = y[:, None] - placed_y
        distance = np.sqrt(dx * dx + dy * dy)
        free = inside & np.all(distance >= clearance + _EXACT_BAND, axis=1)
        close = inside & ~free & np.all(distance >= clearance - _EXACT_BAND, axis=1)
        for i in np.flatnonzero(close):  # within the band of some radius sum: decide exactly
            free[i] = all(
                math.hypot(float(dx[i, j]), float(dy[i, j])) >= float(clearance[j])
                for j in range(len(clearance))
            )
    hits = np.flatnonzero(free)
    return int(hits[0]) if len(hits) else None
