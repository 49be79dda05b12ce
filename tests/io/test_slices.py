"""Slices through 3D particle fields (fossph.io.slices), their pictures (fossph.io.plots.slice_figures)
and the optional pyvista rendering (fossph.io.render3d): interpolation, masking of holes, bad input."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import fossph as fs
from fossph.errors import FossphError, InputError
from fossph.io.slices import Plane, Slicer, centre_planes, parse_plane


def _holed_cube(n=11, radius=0.25):
    """A lattice of the unit cube less a cylinder along z through its centre."""
    g = np.linspace(0.0, 1.0, n)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return x[(x[:, 0] - 0.5) ** 2 + (x[:, 1] - 0.5) ** 2 >= radius**2]


def test_parse_plane_and_centre_planes():
    assert parse_plane("x=0.5") == Plane(0, 0.5)
    assert parse_plane(" Z = -1e-2 ") == Plane(2, -0.01)
    assert Plane(1, 0.25).in_plane == (0, 2) and Plane(1, 0.25).text == "y = 0.25"
    assert centre_planes([0, 0, 0], [1, 2, 4]) == [Plane(0, 0.5), Plane(1, 1.0), Plane(2, 2.0)]
    for bad in ("w=1", "x=", "x=nan", "x:0.5", "0.5"):
        with pytest.raises(InputError, match=r"--slice .*expected AXIS=VALUE"):
            parse_plane(bad)


def test_slice_is_linear_exact_and_blank_in_the_hole():
    x = _holed_cube()
    T = 1.0 + x[:, 0] + 2.0 * x[:, 1] - 3.0 * x[:, 2]
    sl = Slicer(x, Plane(2, 0.45), resolution=41)  # between two lattice layers
    values = sl(T)
    assert values.shape == (sl.v.size, sl.u.size) == (41, 41)
    U, V = np.meshgrid(sl.u, sl.v)
    r = np.hypot(U - 0.5, V - 0.5)
    assert np.all(np.isnan(values[r < 0.25 - 0.1]))  # the hole, less a spacing at its edge
    solid = r > 0.25 + 0.1
    assert np.all(np.isfinite(values[solid]))
    exact = 1.0 + U + 2.0 * V - 3.0 * 0.45
    inner = solid & (U > 0.1) & (U < 0.9) & (V > 0.1) & (V < 0.9)
    assert np.max(np.abs(values[inner] - exact[inner])) < 1e-9  # linear interpolation of a linear field
    bump = np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1])  # 0 on the sides: a fit would dip below
    assert np.nanmin(sl(bump)) >= 0.0 and np.nanmax(sl(bump)) <= bump.max()
    with pytest.raises(InputError, match="field has 3 values"):
        sl(np.zeros(3))
    with pytest.raises(InputError, match=r"slice y = 2 is outside the particles \(y from 0 to 1\)"):
        Slicer(x, Plane(1, 2.0))


def test_slice_figures_one_panel_per_plane_probes_marked(tmp_path):
    pytest.importorskip("matplotlib")
    from fossph.io import plots

    x = _holed_cube(9)
    fields = [np.sin(np.pi * x[:, 0]) * s for s in (1.0, 0.5)]
    figs = plots.slice_figures(x, fields[1:], [0.2], probes={"c": (0.5, 0.5, 0.5), "f": (0.2, 0.2, 0.9)})
    assert len(figs) == 1 and figs[0].get_suptitle() == "Temperature, t = 0.2"
    titles = [a.get_title() for a in figs[0].axes if a.get_title()]
    assert titles == ["x = 0.5", "y = 0.5", "z = 0.5"]
    labels = [t.get_text() for t in figs[0].axes[2].texts]
    assert "c" in labels and "(f)" in labels  # on the plane z = 0.5, and off it
    paths = plots.plot_slices_3d([tmp_path / "a.png"], x, fields[:1], [0.1], ["z=0.3"])
    from matplotlib.image import imread

    img = imread(paths[0])
    assert paths[0].stat().st_size > 5_000 and float(img[..., :3].std()) > 0.05
    with pytest.raises(InputError, match="got 2 file names for 1 times"):
        plots.plot_slices_3d([tmp_path / "a.png", tmp_path / "b.png"], x, fields[:1], [0.1])
    with pytest.raises(InputError, match="points must have shape"):
        plots.slice_figures(x[:, :2], fields, [0.1, 0.2])
    with pytest.raises(InputError, match="got 1 times for 2 temperature fields"):
        plots.slice_figures(x, fields, [0.1])


def test_pyvista_missing_is_a_one_line_error(monkeypatch):
    from fossph.io import render3d

    monkeypatch.setitem(sys.modules, "pyvista", None)
    with pytest.raises(FossphError, match=r"^--pyvista needs pyvista: pip install 'fossph\[plot\]'$"):
        render3d.require_pyvista()


def test_pyvista_render_where_it_can(tmp_path):
    pytest.importorskip("pyvista")
    from fossph.io import render3d

    x = fs.box(6).x
    try:
        paths = render3d.render_slices([tmp_path / "v.png"], x, [x[:, 0] * x[:, 1]], [0.5],
                                       centre_planes([0, 0, 0], [1, 1, 1]), probes={"c": (0.5, 0.5, 0.5)},
                                       window=(320, 240))
    except FossphError as err:  # no off-screen OpenGL here: the one-line error is the answer
        assert "cannot render off-screen" in str(err) and "\n" not in str(err)
        pytest.skip(str(err))
    from matplotlib.image import imread

    img = imread(paths[0])
    assert img.shape[:2] == (240, 320) and float(img[..., :3].std()) > 0.05
    sl = Slicer(_holed_cube(), Plane(2, 0.5), resolution=21)
    grid = render3d._grid(render3d.require_pyvista(), sl)  # the hole's cells left out
    assert 0.6 * 20 * 20 < grid.n_cells < 0.9 * 20 * 20 and np.all(sl.inside.ravel()[grid.point_data["row"]])
