"""hrc sim study's stats.json against libraries we did not write, on the study's own trials.csv:
the Greenhouse–Geisser ε and corrected p against pingouin, the Friedman and Wilcoxon tests and the
adjusted intervals against SciPy, Cochran's Q against statsmodels. And the design: each algorithm
in each position equally often.

Each check also shows that the test differs from the naive answer on this data (ε below 1, the
Friedman p away from the ANOVA's, an adjusted interval wider than the plain 95 % one), so the match
is not one of tests that agree anyway.

Usage: study_stats.py OUT_DIR   (the directory `hrc sim study --seeds 1 --out` wrote)
Prints one JSON line of what it compared.
"""
import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pingouin as pg
from scipy import stats
from statsmodels.stats.contingency_tables import cochrans_q

ALGORITHMS = ["hindsight", "predict_then_act", "control"]
PAIRS = [("hindsight", "predict_then_act"), ("hindsight", "control"), ("predict_then_act", "control")]
TOL = 1e-9
# trials.csv has six decimals, hrc computed on the full values: what that rounding can move a
# parametric statistic by. The rank tests see the same order either way.
ROUNDED = 1e-4


class Failed(Exception):
    pass


def close(what, ours, theirs, tol=TOL):
    if not abs(ours - theirs) <= tol * max(1.0, abs(theirs)):
        raise Failed(f"{what}: hrc {ours!r}, the library {theirs!r}")


def main():
    out = Path(sys.argv[1])
    trials = pd.read_csv(out / "trials.csv")
    analysis = json.loads((out / "stats.json").read_text())["per_seed"][0]
    n = trials["participant"].nunique()
    report = {"participants": int(n), "metrics": 0, "wilcoxon": 0}

    # The design: every algorithm in every position n / 3 times.
    positions = trials.groupby(["algorithm", "order"]).size()
    if n % 6 == 0 and set(positions) != {n // 3}:
        raise Failed(f"the orders are not balanced:\n{positions}")
    report["positions"] = sorted(set(int(x) for x in positions))

    wide = {m["metric"]: m for m in analysis["metrics"]}
    eps_below_one = friedman_apart = 0
    for metric, tests in wide.items():
        table = trials.pivot(index="participant", columns="algorithm", values=metric)[ALGORITHMS]
        columns = [table[a].to_numpy() for a in ALGORITHMS]
        anova, friedman = tests["anova"], tests["friedman"]
        if anova is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                pgr = pg.rm_anova(data=trials, dv=metric, within="algorithm", subject="participant",
                                  correction=True, detailed=False)
            row = pgr.iloc[0]
            close(f"{metric}: F", anova["f"], row["F"], ROUNDED)
            close(f"{metric}: p", anova["p"], float(row["p_unc"]), ROUNDED)
            close(f"{metric}: Greenhouse-Geisser epsilon", anova["epsilon_gg"], float(row["eps"]), ROUNDED)
            close(f"{metric}: Greenhouse-Geisser p", anova["p_gg"], float(row["p_GG_corr"]), ROUNDED)
            eps_below_one += anova["epsilon_gg"] < 0.99
            report["metrics"] += 1
        if friedman is not None:
            chi2, p = stats.friedmanchisquare(*[np.round(c, 6) for c in columns])
            close(f"{metric}: Friedman chi2", friedman["chi2"], chi2, 1e-9)
            close(f"{metric}: Friedman p", friedman["p"], p, 1e-9)
            if anova is not None and abs(friedman["p"] - anova["p"]) > 0.05:
                friedman_apart += 1
        for pair, (a, b) in zip(tests["pairwise"], PAIRS):
            x, y = table[a].to_numpy(), table[b].to_numpy()
            w = pair["wilcoxon"]
            if w is not None:
                method = "exact" if w["method"] == "exact" else "asymptotic"
                # Differences of six-decimal values, to six decimals: equal ones tie, as hrc's do.
                d = np.round(x - y, 6)
                r = stats.wilcoxon(d, zero_method="wilcox", correction=False, method=method)
                close(f"{metric} {a}-{b}: Wilcoxon W", w["w"], r.statistic, 1e-12)
                close(f"{metric} {a}-{b}: Wilcoxon p ({method})", w["p"], r.pvalue, 1e-9)
                report["wilcoxon"] += 1
            t = pair["test"]
            if t is not None:
                r = stats.ttest_rel(x, y)
                close(f"{metric} {a}-{b}: t", t["t"], r.statistic, ROUNDED)
                lo, hi = r.confidence_interval(confidence_level=t["confidence"])
                close(f"{metric} {a}-{b}: adjusted interval, low", t["ci"][0], lo, ROUNDED)
                close(f"{metric} {a}-{b}: adjusted interval, high", t["ci"][1], hi, ROUNDED)
                plain = r.confidence_interval(confidence_level=0.95)
                if not hi - lo > plain.high - plain.low:
                    raise Failed(f"{metric} {a}-{b}: the adjusted interval is not wider than 95 %")

    any_collision = (trials.pivot(index="participant", columns="algorithm",
                                  values="collision_time_pct")[ALGORITHMS] > 0).astype(int)
    q = analysis["any_collision"]
    if any_collision.to_numpy().sum() > 0 and q is None:
        raise Failed("trials collided but stats.json has no Cochran's Q")
    if q is not None:
        r = cochrans_q(any_collision.to_numpy(), return_object=True)
        close("Cochran's Q", q["q"], r.statistic, 1e-9)
        close("Cochran's Q p", q["p"], r.pvalue, 1e-9)
        report["cochran_q"] = q["q"]
    if eps_below_one == 0:
        raise Failed("no metric's epsilon is below 1: the correction was not tested")
    if friedman_apart == 0:
        raise Failed("the Friedman p is within 0.05 of the ANOVA's everywhere: not tested apart")
    report["epsilon_below_one"] = eps_below_one
    report["friedman_apart_from_anova"] = friedman_apart
    print(json.dumps(report))


if __name__ == "__main__":
    try:
        main()
    except Failed as e:
        sys.exit(f"study_stats.py: {e}")
