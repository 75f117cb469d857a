"""hrc survey analyze against statsmodels' MixedLM and Cronbach's alpha by its formula, on data
generated here: balanced, unbalanced with missing trials, and a five-point questionnaire of our own.

Usage: survey_check.py HRC SCRATCH_DIR
"""
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import statsmodels.formula.api as smf
from statsmodels.regression.mixed_linear_model import MixedLMParams

HRC, SCRATCH = sys.argv[1], Path(sys.argv[2])
FORMULA = "rating ~ C(algorithm, Treatment('control')) * collision"
ALGORITHMS = ["control", "hindsight", "predict_then_act"]


def generate(seed, participants, scale, reverse, missing, p_collision):
    rng = np.random.default_rng(seed)
    lo, hi = scale
    rows = []
    for p in range(participants):
        u = rng.normal(0, 0.8)
        for a in ALGORITHMS:
            if rng.random() < missing:
                continue
            c = bool(rng.random() < p_collision)
            mid = (lo + hi) / 2
            base = mid + u + {"control": 0, "hindsight": 0.5, "predict_then_act": 0.2}[a] - 0.6 * c
            answers = [int(np.clip(round(base + rng.normal(0, 1.0)), lo, hi)) for _ in reverse]
            answers = [lo + hi - x if r else x for x, r in zip(answers, reverse)]
            row = {"participant": f"P{p:02d}", "algorithm": a, "collision": "true" if c else "false"}
            row.update({f"q{i + 1}": v for i, v in enumerate(answers)})
            rows.append(row)
    return pd.DataFrame(rows)


def questionnaire(path, scale, reverse):
    items = "".join(
        f'[[item]]\nid = "q{i + 1}"\ntext = "item {i + 1}"\nreverse = {str(r).lower()}\n'
        for i, r in enumerate(reverse)
    )
    path.write_text(f'name = "ours"\nscale = [{scale[0]}, {scale[1]}]\n{items}')


def check(name, frame, scale, reverse, q_path):
    csv = SCRATCH / f"{name}.csv"
    frame.to_csv(csv, index=False)
    args = [HRC, "people", "survey", "analyze", "--ratings", str(csv), "--json"]
    if q_path:
        args += ["--questionnaire", str(q_path)]
    got = json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)

    d = pd.read_csv(csv)
    items = d[[f"q{i + 1}" for i in range(len(reverse))]].astype(float)
    for i, r in enumerate(reverse):
        if r:
            items[f"q{i + 1}"] = scale[0] + scale[1] - items[f"q{i + 1}"]
    k = items.shape[1]
    alpha = k / (k - 1) * (1 - items.var(ddof=1).sum() / items.sum(axis=1).var(ddof=1))
    d["rating"] = items.mean(axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = smf.mixedlm(FORMULA, d, groups="participant").fit()

    assert abs(got["cronbach_alpha"] - alpha) < 1e-9, (name, got["cronbach_alpha"], alpha)
    assert got["scale"] == list(scale) and got["questionnaire"]["scale"] == list(scale)
    assert got["reverse_coded"] == [f"q{i + 1}" for i, r in enumerate(reverse) if r]
    assert got["n_participants"] == d.participant.nunique()
    mm = got["mixed_model"]
    assert set(mm["fixed_effects"]) == set(fit.fe_params.index), (mm["fixed_effects"].keys(), fit.fe_params.index)
    worst = 0.0
    for key in fit.fe_params.index:
        e = mm["fixed_effects"][key]
        for ours, theirs in [(e["estimate"], fit.fe_params[key]), (e["se"], fit.bse_fe[key]), (e["p"], fit.pvalues[key])]:
            worst = max(worst, abs(ours - theirs))
    for ours, theirs in [(mm["group_variance"], float(fit.cov_re.iloc[0, 0])), (mm["residual_variance"], fit.scale)]:
        worst = max(worst, abs(ours - theirs))
    # statsmodels' default optimiser (BFGS) stops within about 1e-5 of the optimum; ours solves for
    # the root of the REML score. So: within the 1e-4, and never a worse likelihood.
    assert worst < 1e-4, (name, worst)
    fe = np.array([mm["fixed_effects"][k]["estimate"] for k in fit.fe_params.index])
    psi = mm["group_variance"] / mm["residual_variance"]
    ours = fit.model.loglike(MixedLMParams.from_components(fe, cov_re=np.array([[psi]])), profile_fe=False)
    assert ours >= fit.llf - 1e-9, (name, ours, fit.llf)
    # Table I: the cell means.
    for cell in got["table"]:
        sel = d[(d.algorithm == cell["algorithm"]) & (d.collision == cell["collision"])]
        assert cell["n"] == len(sel)
        if len(sel):
            assert abs(cell["mean"] - sel.rating.mean()) < 1e-12
    print(f"{name}: {len(d)} ratings, {d.participant.nunique()} participants, alpha {alpha:.4f}, "
          f"largest difference from statsmodels {worst:.1e}, REML log-likelihood {ours:.9f} against its {fit.llf:.9f}")


paper = [False, True, False, True, False, True, False, True]
check("balanced", generate(1, 24, (1, 7), paper, 0.0, 0.3), (1, 7), paper, None)
check("unbalanced", generate(2, 17, (1, 7), paper, 0.15, 0.4), (1, 7), paper, None)
ours = [True, False, False, True, False]
q = SCRATCH / "ours.toml"
questionnaire(q, (1, 5), ours)
check("five-point", generate(3, 30, (1, 5), ours, 0.1, 0.25), (1, 5), ours, q)
