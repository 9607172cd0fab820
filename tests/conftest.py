"""Shared test fixtures: tiny hand-made grids where the answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from planner.grid import Cell, GridSpec, OccupancyGrid


def grid_from_ascii(text: str, resolution_m: float = 0.05) -> OccupancyGrid:
    """A grid from a picture: '#' occupied, '.' free, '?' unknown. The first text line is the top (max y)."""
    lines = [ln for ln in text.strip("\n").splitlines()]
    width = max(len(ln) for ln in lines)
    table = {"#": Cell.OCCUPIED, ".": Cell.FREE, "?": Cell.UNKNOWN}
    cells = np.full((len(lines), width), Cell.UNKNOWN, dtype=np.uint8)
    for i, line in enumerate(reversed(lines)):
        for j, ch in enumerate(line):
            cells[i, j] = table[ch]
    return OccupancyGrid(GridSpec(resolution_m, 0.0, 0.0, len(lines), width), cells)


@pytest.fixture
def ascii_grid():
    return grid_from_ascii
