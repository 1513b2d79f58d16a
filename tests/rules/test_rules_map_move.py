"""The map's grid follows the robot cell by cell (``TraversabilityMap._move_to``,
``trav/deploy/mapping.py``): after a move of (dx, dy) cells, new cell (i, j) holds what old
cell (i + dy, j + dx) held, the strips that entered are empty (all six state channels zero),
and a move of the grid's width or more in either axis starts over and counts one recentre.

The expected grid is built here cell by cell from the world index of each cell, not with the
slices the map uses; the moves include one cell along each axis alone, both signs, and the
widths n - 1 (one column of overlap left) and n (none).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from trav.deploy.mapping import TraversabilityMap

RES = 0.1
SIZE = 2.0  # n = 20 cells
N = 20


def move_to_cell(m: TraversabilityMap, cx: int, cy: int) -> None:
    """Move the grid so that its corner is world cell (cx - n // 2, cy - n // 2): the base at
    the centre of world cell (cx, cy), so no floor is near an edge. (``update_points`` calls
    this before it fuses the scan and marks the footprint as driven.)"""
    m._move_to((cx + 0.5) * RES, (cy + 0.5) * RES)


def filled_map() -> TraversabilityMap:
    """A map whose every state value differs: the state is written directly (the update's
    filters and fusion do not matter to the move)."""
    m = TraversabilityMap(size=SIZE, resolution=RES)
    move_to_cell(m, 0, 0)  # the first pose places the grid
    assert m.n == N
    m._state.copy_(torch.arange(1, 6 * N * N + 1, dtype=torch.float32).reshape(6, N, N))
    return m


def expected_after(old: np.ndarray, dx: int, dy: int) -> np.ndarray:
    new = np.zeros_like(old)
    for i in range(N):
        for j in range(N):
            oi, oj = i + dy, j + dx
            if 0 <= oi < N and 0 <= oj < N:
                new[:, i, j] = old[:, oi, oj]
    return new


@pytest.mark.parametrize("dx, dy", [(1, 0), (0, 1), (-1, 0), (0, -1), (3, -2), (-4, 5),
                                    (N - 1, 0), (0, -(N - 1)), (1, 1)])
def test_a_move_shifts_the_state_by_whole_cells_and_empties_what_entered(dx, dy):
    m = filled_map()
    old = m._state.numpy().copy()
    state = m._state
    move_to_cell(m, dx, dy)
    assert m._state is state
    np.testing.assert_array_equal(m._state.numpy(), expected_after(old, dx, dy))
    assert m.recentres == 0
    assert m.origin == pytest.approx(((dx - N // 2) * RES, (dy - N // 2) * RES))


def test_no_move_keeps_everything():
    m = filled_map()
    old = m._state.numpy().copy()
    move_to_cell(m, 0, 0)
    np.testing.assert_array_equal(m._state.numpy(), old)


@pytest.mark.parametrize("dx, dy", [(N, 0), (0, N), (-N, 0), (0, -N), (N + 7, -3)])
def test_a_move_of_the_grid_width_starts_over_and_counts_a_recentre(dx, dy):
    m = filled_map()
    move_to_cell(m, dx, dy)
    assert m.recentres == 1
    assert not m._state.any()
    m._state.fill_(1.0)
    move_to_cell(m, dx + 3 * N, dy)
    assert m.recentres == 2 and not m._state.any()
