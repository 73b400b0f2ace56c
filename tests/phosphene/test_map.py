"""Phosphene maps: exact counts, lattices, fields, noise/dropout, CSV maps."""

from __future__ import annotations

import numpy as np
import pytest

from navaid_plugins.phosphene.phosphene_map import PRESETS, lattice_map, map_from_csv, perturbed, preset_map


@pytest.mark.parametrize("name", list(PRESETS))
def test_presets_have_their_electrode_counts(name):
    m = preset_map(name)
    assert len(m) == PRESETS[name]["n_phosphenes"]
    half_w, half_h = m.field_deg[0] / 2, m.field_deg[1] / 2
    assert np.all(np.abs(m.positions_deg[:, 0]) <= half_w) and np.all(np.abs(m.positions_deg[:, 1]) <= half_h)


def test_argus_ii_is_a_6_by_10_grid():
    m = preset_map("argus-ii")
    assert len(np.unique(m.positions_deg[:, 0].round(6))) == 10
    assert len(np.unique(m.positions_deg[:, 1].round(6))) == 6


@pytest.mark.parametrize("grid", ["rect", "hex"])
@pytest.mark.parametrize("field", ["rect", "circle"])
@pytest.mark.parametrize("n", [484, 1862])
def test_lattices_reach_the_target_count(grid, field, n):
    m = lattice_map(n, 40.0, 4 / 3, grid, field)
    assert len(m) == n
    if field == "circle":
        assert np.all((m.positions_deg[:, 0] / 20) ** 2 + (m.positions_deg[:, 1] / 15) ** 2 <= 1 + 1e-9)


def test_hex_lattice_rows_are_offset_by_half_a_step():
    m = lattice_map(400, 30.0, 1.0, "hex", "rect")
    rows = np.unique(m.positions_deg[:, 1].round(6))
    dy = np.diff(rows)
    np.testing.assert_allclose(dy, m.spacing_deg * np.sqrt(3) / 2, rtol=1e-6)
    xs0 = m.positions_deg[np.isclose(m.positions_deg[:, 1], rows[len(rows) // 2]), 0]
    xs1 = m.positions_deg[np.isclose(m.positions_deg[:, 1], rows[len(rows) // 2 + 1]), 0]
    offset = (xs1.min() - xs0.min()) % m.spacing_deg
    assert np.isclose(offset, m.spacing_deg / 2, atol=1e-6)


def test_noise_and_dropout_are_seeded():
    base = preset_map("paper-484")
    a = perturbed(base, 0.3, 0.1, seed=7)
    b = perturbed(base, 0.3, 0.1, seed=7)
    c = perturbed(base, 0.3, 0.1, seed=8)
    np.testing.assert_array_equal(a.positions_deg, b.positions_deg)
    assert len(a) != len(c) or not np.array_equal(a.positions_deg, c.positions_deg)
    assert 0.8 * len(base) < len(a) < 0.97 * len(base)


def test_csv_map_with_and_without_sizes(tmp_path):
    path = tmp_path / "patient.csv"
    path.write_text("x_deg,y_deg,diameter_deg\n0,0,1.5\n2,0,\n0,2,0.8\n2,2,1.0\n")
    m = map_from_csv(path)
    assert len(m) == 4
    np.testing.assert_allclose(m.diameters_deg, [1.5, 2.0, 0.8, 1.0])  # missing → spacing (2°)
    assert m.field_deg == (4.0, 4.0)
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n0,0\n")
    with pytest.raises(ValueError, match="x_deg"):
        map_from_csv(bad)


def test_neighbours_are_the_adjacent_phosphenes():
    m = lattice_map(100, 10.0, 1.0, "rect", "rect")
    nb = m.neighbours()
    centre = int(np.argmin(np.hypot(*m.positions_deg.T)))
    dists = np.hypot(*(m.positions_deg[nb[centre]] - m.positions_deg[centre]).T)
    assert np.all(dists <= 1.6 * m.spacing_deg)
    assert (np.isclose(dists, m.spacing_deg)).sum() == 4
