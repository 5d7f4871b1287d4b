"""Zero-level extraction of 2-D grid functions to shapely polygons (via contourpy)."""

from __future__ import annotations

import numpy as np

from reach.levelset.grid import Grid
from sysid.errors import InputError


def sublevel_polygon(grid: Grid, values: np.ndarray, level: float = 0.0):
    """The region ``{values <= level}`` of a 2-D grid function as a shapely geometry.

    The boundary is the piecewise-linear (marching squares) zero level of the multilinear
    interpolant; the region is clipped to the grid's domain.

    Parameters
    ----------
    grid : Grid
        2-D grid.
    values : array, shape grid.shape
        Implicit function (``values[i, j]`` at ``(x1[i], x2[j])``: axis 0 = theta / x1).
    level : float

    Returns
    -------
    shapely Polygon or MultiPolygon (empty if no value is <= level)

    Examples
    --------
    >>> g = Grid.from_bounds(-1.0, 1.0, 101, ndim=2)
    >>> x, y = g.coords
    >>> round(sublevel_polygon(g, np.hypot(x, y) - 0.5).area, 3)
    0.785
    """
    import shapely  # imported here: `sfe` builds its parser from reach.levelset without it
    from contourpy import FillType, contour_generator
    from shapely.geometry import MultiPolygon, Polygon

    if grid.ndim != 2:
        raise InputError(f"sublevel_polygon needs a 2-D grid, got {grid.ndim} dimensions")
    v = np.asarray(values, float)
    if v.shape != grid.shape:
        raise InputError(f"values have shape {v.shape}, grid {grid.shape}")
    if not np.any(v <= level):
        return Polygon()
    x1, x2 = grid.axes
    lower = min(float(np.nanmin(v)), level) - 1.0
    gen = contour_generator(x1, x2, v.T, fill_type=FillType.OuterOffset)
    points, offsets = gen.filled(lower, level)
    polys = []
    for pts, off in zip(points, offsets):
        rings = [pts[off[i]:off[i + 1]] for i in range(len(off) - 1)]
        rings = [r for r in rings if len(r) >= 4]
        if rings:
            polys.append(Polygon(rings[0], rings[1:]))
    if not polys:
        return Polygon()
    geom = shapely.make_valid(MultiPolygon(polys)) if len(polys) > 1 else polys[0]
    return geom if geom.is_valid else shapely.make_valid(geom)
