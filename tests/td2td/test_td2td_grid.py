"""The command grid: cell order, polar conversion, and agreement with the env's command geometry."""

import numpy as np
import pytest
import warp as wp

from cassie_warp.kernels.commands import command_offset, command_point
from cassie_warp.td2td.grid import GridSpec, cartesian_to_polar, polar_to_cartesian, rotate


def test_default_grid_covers_the_training_commands():
    g = GridSpec()
    assert g.shape == (30, 30) and g.num_cells == 900
    # 0.05 m cells: 1.5 m / 30 along both axes.
    assert np.allclose(g.cell_size, (0.05, 0.05))
    assert np.isclose(g.x_centers()[0], -0.575) and np.isclose(g.x_centers()[-1], 0.875)
    assert np.isclose(g.y_centers()[0], -0.725) and np.isclose(g.y_centers()[-1], 0.725)
    L = g.cell_commands()[:, 0]
    # Forward and sideways reach past the trained L = 0.8 m; the corners go beyond it.
    assert g.x_range[1] > 0.8 and g.y_range[1] < 0.8 < L.max()


def test_cell_order_is_row_major_with_rows_along_x():
    g = GridSpec(nx=5, ny=3, x_range=(-1.0, 1.5), y_range=(-0.3, 0.3))
    xy = g.cell_xy()
    for i in range(g.nx):
        for j in range(g.ny):
            k = i * g.ny + j
            assert g.cell_index(i, j) == k
            assert tuple(g.cell_ij(k)) == (i, j)
            assert np.allclose(xy[k], (g.x_centers()[i], g.y_centers()[j]))
    # A flat per-cell array reshaped to (nx, ny) is the map indexed [i (x), j (y)].
    m = xy[:, 0].reshape(g.shape)
    assert np.allclose(m[:, 0], g.x_centers()) and np.allclose(m[2], g.x_centers()[2])
    assert np.array_equal(g.xy_to_cell(xy), np.arange(g.num_cells))
    assert g.xy_to_cell([[-1.01, 0.0], [0.0, 0.31], [1.5, 0.0]]).tolist() == [-1, -1, -1]
    assert GridSpec.from_dict(g.to_dict()) == g


def test_polar_round_trip():
    g = GridSpec()
    xy = g.cell_xy()
    cmd = cartesian_to_polar(xy)
    assert np.all(cmd[:, 0] >= 0) and np.all((cmd[:, 1] > -np.pi) & (cmd[:, 1] <= np.pi))
    assert np.allclose(polar_to_cartesian(cmd), xy, atol=1e-12)
    rng = np.random.default_rng(0)
    polar = np.stack([rng.uniform(0.01, 1.0, 200), rng.uniform(-np.pi + 1e-6, np.pi, 200)], -1)
    assert np.allclose(cartesian_to_polar(polar_to_cartesian(polar)), polar, atol=1e-9)
    # theta > 0 is to the left: a pure leftward step.
    assert np.allclose(cartesian_to_polar([0.0, 0.3]), [0.3, np.pi / 2])


@wp.kernel
def _geometry(cmd: wp.array[wp.vec2], heading: wp.array[float], point: wp.array[wp.vec2], offset: wp.array[wp.vec2]):
    i = wp.tid()
    point[i] = command_point(cmd[i])
    offset[i] = command_offset(cmd[i], heading[i])


@pytest.mark.parametrize("seed", [0, 1])
def test_grid_commands_land_where_the_env_puts_targets(seed):
    """A cell's polar command, through the env's own functions, points at the cell's (x, y): in
    the heading frame (command_point), and rotated by the heading in the world (command_offset)."""
    g = GridSpec()
    cmd = g.cell_commands()
    heading = np.random.default_rng(seed).uniform(-np.pi, np.pi, len(cmd))
    point = wp.zeros(len(cmd), dtype=wp.vec2)
    offset = wp.zeros(len(cmd), dtype=wp.vec2)
    wp.launch(
        _geometry,
        dim=len(cmd),
        inputs=[wp.array(cmd, dtype=wp.vec2), wp.array(heading, dtype=float)],
        outputs=[point, offset],
    )
    assert np.allclose(point.numpy(), g.cell_xy(), atol=1e-5)
    assert np.allclose(offset.numpy(), rotate(g.cell_xy(), heading), atol=1e-5)


def test_bad_grids_are_refused():
    with pytest.raises(ValueError):
        GridSpec(nx=0)
    with pytest.raises(ValueError):
        GridSpec(x_range=(0.5, 0.5))
