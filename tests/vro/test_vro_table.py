"""Table I arithmetic against the CRC paper's own Table I."""

from __future__ import annotations

import pytest

from navaid_plugins.vro_ficp.table import format_table_one, table_one

#: the paper's Table I, Group I (feature-rich) and Group II (feature-sparse): (DR %, PGO %)
GROUP_I = [(4.45, 2.65), (2.97, 2.37), (2.71, 3.07), (2.66, 2.50), (1.2, 1.33), (2.03, 2.28), (2.05, 0.46), (5.7, 4.71), (3.3, 3.79)]
GROUP_II = [(3.01, 1.15), (3.58, 2.50), (2.42, 2.23), (4.17, 2.75), (2.21, 1.64)]


def test_table_one_reproduces_the_papers_means_and_deviations():
    rows = [{"scene": f"I-{k}", "sparse": False, "length_m": 30.0, "fpe_dr": dr, "fpe_pgo": pgo} for k, (dr, pgo) in enumerate(GROUP_I, 1)]
    rows += [{"scene": f"II-{k}", "sparse": True, "length_m": 30.0, "fpe_dr": dr, "fpe_pgo": pgo} for k, (dr, pgo) in enumerate(GROUP_II, 1)]
    table = table_one(rows)
    assert [round(r["er"], 2) for r in table["loops"][:3]] == [1.80, 0.60, -0.36]
    assert table["groups"]["I"]["mean_er"] == pytest.approx(0.43, abs=0.005)
    assert table["groups"]["I"]["std_er"] == pytest.approx(0.86, abs=0.005)
    assert table["groups"]["II"]["mean_er"] == pytest.approx(1.02, abs=0.005)
    # the paper computed from unrounded FPEs: 0.67 there, 0.663 from its two-decimal figures
    assert table["groups"]["II"]["std_er"] == pytest.approx(0.67, abs=0.01)
    assert not table["groups"]["I"]["pgo_better_everywhere"]
    assert table["groups"]["II"]["pgo_better_everywhere"]
    text = format_table_one(table)
    assert "group II: mean ER 1.02, std 0.66, PGO better on every loop: True" in text
