"""Placement's read-ahead draws: the same values and generator states as the scalar calls,
so the faster disc search lays out exactly the -v0 scenes it replaced."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgrasp_env.objects.object_set import load_object_set
from lgrasp_env.scene import object_placement as placement
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.disc_spot_search import find_disc_spot, find_disc_spot_scalar
from lgrasp_env.scene.draw_read_ahead import DrawReadAhead, emulation_matches, supports


def test_read_ahead_matches_scalar_calls_and_state():
    assert emulation_matches()
    for seed in range(20):
        real, emulated = np.random.default_rng(seed), np.random.default_rng(seed)
        real.integers(7)  # start with PCG64's 32-bit buffer full
        emulated.integers(7)
        draws = DrawReadAhead(emulated, block=4)
        choices = np.random.default_rng(1000 + seed).integers(0, 4, size=300)
        for kind in choices:
            if kind == 0:
                assert draws.random() == real.random()
            elif kind == 1:
                assert draws.uniform(-math.pi, math.pi) == real.uniform(-math.pi, math.pi)
            elif kind == 2:
                n = int(1 + seed % 9)  # includes integers(1), which draws nothing
                assert draws.integers(n) == real.integers(n)
            else:
                n = (1 << 31) + seed  # Lemire's method rejects about half of these
                assert draws.integers(n) == real.integers(n)
        draws.commit()
        assert emulated.bit_generator.state == real.bit_generator.state
        assert emulated.random() == real.random()


def test_commit_at_a_mark_rewinds_to_it():
    rng, reference = np.random.default_rng(3), np.random.default_rng(3)
    draws = DrawReadAhead(rng)
    draws.random()
    draws.integers(5)
    mark = draws.position
    for _ in range(50):
        draws.random()
    draws.commit(mark)
    reference.random()
    reference.integers(5)
    assert rng.bit_generator.state == reference.bit_generator.state


def test_other_bit_generators_use_the_scalar_calls():
    assert not supports(np.random.Generator(np.random.Philox(0)))
    assert supports(np.random.default_rng(0))


@pytest.mark.parametrize("touching", [0.0, 0.5, 1.0])
def test_disc_search_matches_the_scalar_loop(touching: float):
    arena = ArenaConfig()
    found = failed = 0
    for seed in range(150):
        layout = np.random.default_rng(seed)
        count = int(layout.integers(0, 7))
        placed = [
            (
                0.5 + layout.uniform(-0.12, 0.12),
                layout.uniform(-0.17, 0.17),
                layout.uniform(0.02, 0.1),
            )
            for _ in range(count)
        ]
        radius = float(layout.uniform(0.02, 0.13))
        fast, scalar = np.random.default_rng(seed), np.random.default_rng(seed)
        spot = find_disc_spot(fast, placed, radius, touching, arena, 200)
        assert spot == find_disc_spot_scalar(scalar, placed, radius, touching, arena, 200)
        assert fast.bit_generator.state == scalar.bit_generator.state
        found, failed = found + (spot is not None), failed + (spot is None)
    assert found > 20 and failed > 20  # both outcomes exercised


@pytest.mark.parametrize("buffered", [False, True])
@pytest.mark.parametrize("touching", [0.0, 0.5, 1.0])
def test_a_covered_workspace_draws_what_the_scalar_loop_draws(touching: float, buffered: bool):
    """Big discs that leave no free centre: the search skips the geometry but leaves the
    generator exactly where 200 scalar tries leave it (one placed disc, and several, whose
    anchor draws use 32-bit halves, with PCG64's half buffered or not at the start)."""
    from lgrasp_env.scene import disc_spot_search

    arena = ArenaConfig()
    (cx, cy), (hx, hy) = arena.workspace_center, arena.workspace_half_size
    covered = 0
    for seed in range(40):
        layout = np.random.default_rng(seed)
        big = (cx + layout.uniform(-0.03, 0.03), cy + layout.uniform(-0.03, 0.03), max(hx, hy))
        others = [(cx + layout.uniform(-0.1, 0.1), cy, 0.03) for _ in range(seed % 3)]
        placed = [big, *others]
        radius = float(layout.uniform(0.05, min(hx, hy)))
        args = (placed, radius, touching, arena, 200)
        fast, scalar = np.random.default_rng(seed), np.random.default_rng(seed)
        if buffered:
            fast.integers(7), scalar.integers(7)
        x_low, x_high = cx - hx + radius, cx + hx - radius
        y_low, y_high = cy - hy + radius, cy + hy - radius
        covered += disc_spot_search._covering_disc(placed, radius, x_low, x_high, y_low, y_high)
        assert find_disc_spot(fast, *args) == find_disc_spot_scalar(scalar, *args)
        assert fast.bit_generator.state == scalar.bit_generator.state
        assert fast.random() == scalar.random()
    assert covered >= 30  # the shortcut ran, for one disc and for several


def test_a_disc_that_leaves_a_sliver_free_is_searched():
    # Clearance just past the farthest corner: the corner is free, so no shortcut.
    from lgrasp_env.scene import disc_spot_search

    arena = ArenaConfig()
    (cx, cy), (hx, hy) = arena.workspace_center, arena.workspace_half_size
    radius = 0.05
    corner = math.hypot(hx - radius, hy - radius)
    placed = [(cx, cy, corner - radius - 1e-6)]
    bounds = (cx - hx + radius, cx + hx - radius, cy - hy + radius, cy + hy - radius)
    assert not disc_spot_search._covering_disc(placed, radius, *bounds)
    placed_far = [(cx, cy, corner - radius + 1e-6)]
    assert disc_spot_search._covering_disc(placed_far, radius, *bounds)


def test_disc_search_decides_touching_discs_exactly():
    # Put a placed disc within a few ulp of the first try's radius sum: the vectorised test
    # must defer to math.hypot there, as the scalar loop does (>= keeps a touching disc).
    arena = ArenaConfig()
    (cx, cy), (hx, hy) = arena.workspace_center, arena.workspace_half_size
    radius, placed_radius = 0.05, 0.03
    outcomes = set()
    for seed in range(10):
        replay = np.random.default_rng(seed)
        replay.uniform(-math.pi, math.pi)  # yaw
        replay.random()  # touching? (never, at probability 0)
        x = replay.uniform(cx - hx + radius, cx + hx - radius)
        y = replay.uniform(cy - hy + radius, cy + hy - radius)
        clearance = placed_radius + radius
        for ulps in range(-3, 4):
            px = x + clearance + ulps * np.spacing(clearance)
            placed = [(px, y, placed_radius)]
            fast, scalar = np.random.default_rng(seed), np.random.default_rng(seed)
            spot = find_disc_spot(fast, placed, radius, 0.0, arena, 1)
            assert spot == find_disc_spot_scalar(scalar, placed, radius, 0.0, arena, 1)
            assert fast.bit_generator.state == scalar.bit_generator.state
            outcomes.add(spot is not None)
    assert outcomes == {True, False}


def test_pose_index_matches_generator_choice():
    objects = load_object_set("primitives").objects
    for graspable_only in (False, True):
        for seed in range(30):
            fast, reference = np.random.default_rng(seed), np.random.default_rng(seed)
            for obj in objects:
                weights = np.array([p.probability for p in obj.resting_poses], dtype=np.float64)
                if graspable_only and obj.graspable:
                    weights *= np.array([bool(p.grasps) for p in obj.resting_poses], dtype=float)
                expected = int(reference.choice(len(weights), p=weights / weights.sum()))
                assert placement._sample_pose_index(obj, fast, graspable_only) == expected
            assert fast.bit_generator.state == reference.bit_generator.state


def test_chunk_positions_follow_lemire_redraws():
    # integers(n) near 2**31 redraws about half the time: the try positions and the marks
    # must still follow the scalar calls (placements never have that many anchors, but the
    # redraw path is the same code).
    from lgrasp_env.scene.disc_spot_search import _chunk_draws

    count = (1 << 31) + 12345
    for seed in range(10):
        reference = np.random.default_rng(seed)
        draws = DrawReadAhead(np.random.default_rng(seed))
        starts, values_at, anchors, marks = _chunk_draws(draws, draws.position, 40, count, 0.7)
        for t in range(40):
            reference.random()  # yaw
            if reference.random() < 0.7:
                assert anchors[t] == reference.integers(count)
            else:
                assert anchors[t] == -1
            assert draws.doubles[values_at[t]] == reference.random()
            reference.random()
        rng = np.random.default_rng(seed)
        DrawReadAhead(rng).commit(marks[-1])
        assert rng.bit_generator.state == reference.bit_generator.state
