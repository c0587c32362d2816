"""The statistics against published worked examples, at the printed precision.

* Field, *Discovering Statistics Using SPSS* (3rd ed., 2009), section 13.4, the
  "Bushtucker" data (8 celebrities x 4 foods, time to retch in s): F(3, 21) = 3.79,
  p = .026; Mauchly's W = .136, chi2(5) = 11.41, p = .047; Greenhouse-Geisser
  epsilon = .533, corrected p = .063; Huynh-Feldt epsilon = .666, corrected p = .048.
* Student's sleep data (Cushny & Peebles 1905), R's ``t.test(extra ~ group, data = sleep,
  paired = TRUE)``: t = -4.0621, df = 9, p-value = 0.002833.
* Printed tables of the studentized range (e.g. Harter 1960; Kirk, *Experimental Design*,
  Table E.7): q_.05(k=3, df=14) = 3.70, q_.05(4, 20) = 3.96, q_.01(3, 14) = 4.89.
* The paper's Table 1: eight integer scores per shading exist with exactly its min/max,
  mean and sd; the se of each is then sd / sqrt(8), which the paper prints for LS (0.693)
  and, swapped, for AO and DI (it prints 0.796 for AO and 0.977 for DI; sd / sqrt(8) is
  0.977 for AO and 0.796 for DI).
* The paper's F(2, 14) = 28.385: with Table 1's means it fixes the within-subject MSE
  (SS_error = 74.25), hence every Tukey q; the pairing of the scores below is one of
  18600 that give F = 28.38496. Tukey with that MSE then gives exactly the paper's levels:
  LS-AO p < .01, LS-DI p < .001, AO-DI p < .05 (only "moderately significant").
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("pingouin", reason="luxel[study] is not installed")

from luxel.study import stats  # noqa: E402
from luxel.study.analysis import dprime_2afc, table1  # noqa: E402

BUSHTUCKER = [[8, 7, 1, 6], [9, 5, 2, 5], [6, 2, 3, 8], [5, 3, 1, 9], [8, 4, 5, 8],
              [7, 5, 6, 7], [10, 2, 7, 2], [12, 6, 8, 1]]
FOODS = ["stick_insect", "kangaroo_testicle", "fish_eye", "witchetty_grub"]


def _long(rows, levels, dv="y"):
    return pd.DataFrame([(i, levels[j], r[j]) for i, r in enumerate(rows)
                         for j in range(len(levels))], columns=["s", "level", dv])


def test_rm_anova_field_bushtucker():
    a = stats.rm_anova(_long(BUSHTUCKER, FOODS), "s", "level", "y")
    assert (a["df1"], a["df2"]) == (3, 21)
    assert round(a["F"], 2) == 3.79
    assert round(a["p"], 3) == 0.026
    assert round(a["mauchly_W"], 3) == 0.136
    assert round(a["mauchly_chi2"], 2) == 11.41
    assert round(a["mauchly_p"], 3) == 0.047
    assert round(a["eps_gg"], 3) == 0.533
    assert round(a["p_gg"], 3) == 0.063
    assert round(a["eps_hf"], 3) == 0.666
    assert round(a["p_hf"], 3) == 0.048
    # partial eta^2 = SS_effect / (SS_effect + SS_error) = 83.125 / (83.125 + 153.375)
    assert a["eta2_partial"] == pytest.approx(83.125 / 236.5)


def test_paired_t_student_sleep():
    g1 = [0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0]
    g2 = [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4]
    rows = stats.posthoc(_long(list(zip(g1, g2)), ["g1", "g2"]), "s", "level", "y")
    assert len(rows) == 1
    r = rows[0]
    assert round(r["t"], 4) == -4.0621 and r["df"] == 9
    assert round(r["p_unc"], 6) == 0.002833
    assert r["p_holm"] == r["p_bonf"] == r["p_unc"]  # one comparison: nothing to correct
    assert round(r["diff"], 2) == -1.58


@pytest.mark.parametrize("q, k, df, alpha", [(3.70, 3, 14, 0.05), (3.96, 4, 20, 0.05),
                                             (4.89, 3, 14, 0.01)])
def test_tukey_matches_printed_studentized_range(q, k, df, alpha):
    # Means spaced so that the largest pair has exactly the tabled q (mse / n = 1).
    means = {f"m{i}": 0.0 for i in range(k)}
    means["m0"] = q
    rows = stats.tukey_within(means, mse=4.0, n=4, df=df)
    top = max(rows, key=lambda r: r["q"])
    assert top["q"] == pytest.approx(q)
    assert top["p_tukey"] == pytest.approx(alpha, abs=0.0015)  # the table's 2 decimals


def test_tukey_uses_the_within_subject_error():
    a = stats.rm_anova(_long(BUSHTUCKER, FOODS), "s", "level", "y")
    rows = stats.posthoc(_long(BUSHTUCKER, FOODS), "s", "level", "y", order=FOODS)
    assert [(r["a"], r["b"]) for r in rows][:3] == [(FOODS[0], FOODS[1]), (FOODS[0], FOODS[2]),
                                                   (FOODS[0], FOODS[3])]
    r = rows[1]  # stick insect (8.125) vs fish eye (4.125)
    assert r["diff"] == pytest.approx(4.0)
    assert a["mse"] == pytest.approx(153.375 / 21)
    assert r["q"] == pytest.approx(4.0 / np.sqrt(a["mse"] / 8))
    p = [x["p_unc"] for x in rows]
    assert [x["p_bonf"] for x in rows] == pytest.approx([min(1, 6 * v) for v in p])
    assert all(x["p_holm"] <= x["p_bonf"] + 1e-15 for x in rows)


def test_descriptives_and_bad_tables():
    d = stats.descriptives(stats.wide(_long(BUSHTUCKER, FOODS), "s", "level", "y"))
    assert d["stick_insect"]["mean"] == pytest.approx(8.125)
    assert d["stick_insect"]["n"] == 8
    assert d["stick_insect"]["se"] == pytest.approx(d["stick_insect"]["sd"] / np.sqrt(8))
    df = _long(BUSHTUCKER, FOODS)
    with pytest.raises(ValueError, match="lack some levels"):
        stats.wide(df.iloc[1:], "s", "level", "y")
    with pytest.raises(ValueError, match="no column 'rt'"):
        stats.wide(df, "s", "level", "rt")


#: Integer scores (numbers correct of 28) with exactly the paper's Table 1 min/max, mean, sd.
TABLE1 = {"LS": [11, 16, 11, 15, 15, 15, 15, 15], "AO": [15, 22, 15, 20, 20, 20, 20, 22],
          "DI": [19, 26, 20, 23, 23, 23, 24, 24]}


def test_table1_reproduces_the_papers_printed_statistics():
    t = {r["shading"]: r for r in table1(pd.DataFrame(TABLE1), ["LS", "AO", "DI"])}
    printed = {"LS": (11, 16, 14.125, 1.959), "AO": (15, 22, 19.250, 2.765),
               "DI": (19, 26, 22.750, 2.252)}
    for s, (lo, hi, mean, sd) in printed.items():
        assert (t[s]["min"], t[s]["max"]) == (lo, hi)
        assert round(t[s]["mean"], 3) == mean and round(t[s]["sd"], 3) == sd
    assert round(t["LS"]["se"], 3) == 0.693  # as printed
    # The paper prints AO 0.796 and DI 0.977: the two se values are swapped there.
    assert round(t["AO"]["se"], 3) == 0.977 and round(t["DI"]["se"], 3) == 0.796


def test_dprime_2afc():
    # Macmillan & Creelman: d'_2AFC = (z(H) - z(F)) / sqrt 2; symmetric, 0 at chance.
    assert dprime_2afc(50, 100, 50, 100) == pytest.approx(0.0)
    h, f = (80 + 0.5) / 101, (20 + 0.5) / 101
    from scipy.stats import norm

    assert dprime_2afc(80, 100, 20, 100) == pytest.approx((norm.ppf(h) - norm.ppf(f)) / 2 ** 0.5)
    assert np.isfinite(dprime_2afc(10, 10, 0, 10))  # log-linear correction keeps it finite


#: One pairing of TABLE1's scores across 8 participants with the paper's F(2, 14) = 28.385
#: (found by exhaustive search over the multiset permutations; not the paper's raw data,
#: which is not published).
PAIRED = {"LS": [11, 16, 11, 15, 15, 15, 15, 15], "AO": [15, 15, 20, 20, 20, 20, 22, 22],
          "DI": [23, 19, 26, 23, 24, 24, 20, 23]}


def test_anova_and_tukey_reproduce_the_papers_results():
    df = pd.DataFrame([(i, s, PAIRED[s][i]) for s in PAIRED for i in range(8)],
                      columns=["participant", "shading", "correct"])
    res = stats.analyze_table(df, "participant", "shading", "correct", ["LS", "AO", "DI"])
    a = res["anova"]
    assert (a["df1"], a["df2"]) == (2, 14) and round(a["F"], 3) == 28.385 and a["p"] < 0.001
    assert a["ss_error"] == pytest.approx(74.25)
    t = {(r["a"], r["b"]): r["p_tukey"] for r in res["posthoc"]}
    assert t[("LS", "AO")] < 0.01 and t[("LS", "DI")] < 0.001
    assert 0.01 < t[("AO", "DI")] < 0.05
