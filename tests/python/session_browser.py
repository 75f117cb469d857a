"""A whole session of `hrc session` in a real browser (Debian's chromium, PyPI selenium), and its
analysis checked against PyPI statsmodels.

An experimenter registers two participants on the console and runs their three trials each on the
simulated cell; after each trial the participant answers the survey on the survey page (a second
browser). The server is SIGKILLed twice and started again: once with a survey half answered (the
answers must still be there on a reload), once while a trial runs (it must come back interrupted,
and run again). Then `hrc data analyze --session DB --json` must give what statsmodels' MixedLM and
Cronbach's alpha give on the answers this script entered, with the collisions the trials had.

Usage: session_browser.py --hrc HRC --db DB --port PORT --shots DIR [--speed S]
Prints one JSON object of what it did and measured; exits non-zero, saying why, when a check fails.
"""

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
import urllib.request
import warnings

os.environ["SE_OFFLINE"] = "true"
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import statsmodels.formula.api as smf  # noqa: E402
from selenium import webdriver  # noqa: E402
from selenium.common.exceptions import StaleElementReferenceException, WebDriverException  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

CHROMIUM = os.environ.get("HRC_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("HRC_CHROMEDRIVER", "/usr/bin/chromedriver")
ITEMS = [f"q{i}" for i in range(1, 9)]
REVERSE = {"q2", "q4", "q6", "q8"}


class Failed(Exception):
    pass


def browser():
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1300,1000", "--hide-scrollbars"]:
        opts.add_argument(a)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def wait_for(what, fn, timeout=60, every=0.1):
    start = time.monotonic()
    last = None
    while time.monotonic() - start < timeout:
        try:
            v = fn()
            if v:
                return v
        except (StaleElementReferenceException, WebDriverException) as e:
            last = e
        time.sleep(every)
    raise Failed(f"timed out after {timeout} s waiting for {what} ({last})")


class Server:
    def __init__(self, args):
        self.args = args
        self.proc = None
        self.url = f"http://127.0.0.1:{args.port}"

    def start(self):
        cmd = [self.args.hrc, "people", "session", "--db", self.args.db, "--listen", f"127.0.0.1:{self.args.port}",
               "--speed", self.args.speed, "--seed", "3"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     start_new_session=True)
        wait_for("the session server", lambda: self.state() is not None, timeout=30)

    def kill(self):
        # SIGKILL: no handler runs, nothing is flushed but what was committed.
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait()

    def state(self):
        try:
            with urllib.request.urlopen(self.url + "/api/state", timeout=2) as r:
                return json.load(r)
        except OSError:
            return None

    def trial(self, code, n):
        s = self.state()
        p = next(p for p in s["participants"] if p["code"] == code)
        return p["trials"][n - 1]


def click(d, css, timeout=30):
    def go():
        d.find_element(By.CSS_SELECTOR, css).click()
        return True
    wait_for(f"clickable {css}", go, timeout)


def register(console, code):
    console.find_element(By.ID, "code").send_keys(code)
    console.find_element(By.ID, "consent").click()
    console.find_element(By.ID, "register-button").click()
    wait_for(f"{code} on the console",
             lambda: any(td.text == code for td in console.find_elements(By.CSS_SELECTOR, "#participants td")))


def run_trial(server, console, code, n, timeout=120):
    click(console, f'[data-start="{code}-{n}"]')
    wait_for(f"{code} trial {n} to finish",
             lambda: server.trial(code, n)["status"] in ("done", "stopped", "failed"), timeout)
    t = server.trial(code, n)
    if t["status"] != "done":
        raise Failed(f"{code} trial {n}: {t['status']} {t.get('error')}")
    return t


def answers_for(rng, level):
    """Raw answers: a participant's level plus noise, asked in the negative where reversed."""
    out = {}
    for q in ITEMS:
        v = int(min(7, max(1, round(level + rng.gauss(0, 0.8)))))
        out[q] = 8 - v if q in REVERSE else v
    return out


def open_survey(survey, timeout=30):
    wait_for("the survey form", lambda: survey.find_element(By.ID, "form").is_displayed()
             and survey.find_elements(By.CSS_SELECTOR, '.scale button[data-item="q1"]'), timeout)


def answer(survey, items, given):
    for q in items:
        click(survey, f'.scale button[data-item="{q}"][data-value="{given[q]}"]')
        wait_for(f"{q} marked", lambda: survey.find_element(
            By.CSS_SELECTOR, f'.scale button[data-item="{q}"][data-value="{given[q]}"]').get_attribute("aria-checked") == "true")


def submit(survey):
    wait_for("submit enabled", lambda: survey.find_element(By.ID, "submit").is_enabled())
    click(survey, "#submit")
    wait_for("the thanks", lambda: survey.find_element(By.ID, "thanks").is_displayed())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hrc", required=True)
    ap.add_argument("--db", required=True)
    ap.add_argument("--port", required=True)
    ap.add_argument("--shots", required=True)
    ap.add_argument("--speed", default="15")
    args = ap.parse_args()
    os.makedirs(args.shots, exist_ok=True)
    rng = random.Random(5)
    server = Server(args)
    server.start()
    console, survey = browser(), browser()
    entered = {}  # (code, trial) -> raw answers
    report = {"kills": []}
    try:
        console.get(server.url + "/")
        survey.get(server.url + "/survey")
        register(console, "P01")
        register(console, "P02")
        levels = {"P01": 5.2, "P02": 3.4}
        shift = {"hindsight": 0.6, "predict_then_act": 0.2, "control": 0.0}
        for code in ["P01", "P02"]:
            for n in (1, 2, 3):
                t = run_trial(server, console, code, n) if not (code == "P02" and n == 3) else None
                if code == "P02" and n == 3:
                    # Killed while the trial runs: it comes back interrupted, and runs again.
                    click(console, f'[data-start="{code}-3"]')
                    wait_for("P02 trial 3 running", lambda: server.trial(code, 3)["status"] == "running")
                    time.sleep(0.5)
                    server.kill()
                    report["kills"].append("while P02's trial 3 ran")
                    server.start()
                    t = server.trial(code, 3)
                    if t["status"] != "interrupted" or not t["recording"]:
                        raise Failed(f"after the kill P02 trial 3 is {t}")
                    console.refresh()
                    t = run_trial(server, console, code, 3)
                    if t["attempts"] != 2:
                        raise Failed(f"P02 trial 3 ran {t['attempts']} times")
                    console.save_screenshot(os.path.join(args.shots, "session-console.png"))
                given = answers_for(rng, levels[code] + shift[t["algorithm"]])
                entered[(code, n)] = (t, given)
                open_survey(survey)
                if survey.find_element(By.ID, "submit").is_enabled():
                    raise Failed("the survey can be submitted before it is answered")
                if code == "P02" and n == 2:
                    # Half answered, then the server is killed: the answers must be there after.
                    answer(survey, ITEMS[:4], given)
                    refused = survey.execute_async_script(
                        "const done = arguments[arguments.length - 1];"
                        "fetch('/api/submit', {method: 'POST', headers: {'Content-Type': 'application/json'},"
                        " body: JSON.stringify({participant: 2, position: 1})}).then(r => done(r.status));")
                    if refused != 409:
                        raise Failed(f"an incomplete survey was answered {refused}, not refused")
                    survey.save_screenshot(os.path.join(args.shots, "session-survey.png"))
                    server.kill()
                    report["kills"].append("with P02's second survey half answered")
                    server.start()
                    survey.refresh()
                    open_survey(survey)
                    for q in ITEMS[:4]:
                        b = survey.find_element(By.CSS_SELECTOR, f'.scale button[data-item="{q}"][data-value="{given[q]}"]')
                        if b.get_attribute("aria-checked") != "true":
                            raise Failed(f"{q} was lost with the server")
                    answer(survey, ITEMS[4:], given)
                else:
                    answer(survey, ITEMS, given)
                submit(survey)
        # Everything the console confirmed is in the database.
        s = server.state()
        for p in s["participants"]:
            for t in p["trials"]:
                if not (t["status"] == "done" and t["surveyed"] and t["checksum"]):
                    raise Failed(f"{p['code']} trial {t['position'] + 1}: {t}")
        orders = {p["code"]: [t["algorithm"] for t in p["trials"]] for p in s["participants"]}
        report["orders"] = orders
    finally:
        console.quit()
        survey.quit()
        server.kill()

    got = json.loads(subprocess.run([args.hrc, "data", "analyze", "--session", args.db, "--json"],
                                    check=True, capture_output=True, text=True).stdout)
    rows = []
    for (code, n), (t, given) in entered.items():
        m = t["metrics"]
        collision = m["collision_time_pct"] > 0 or m["contact_s"] > 0
        rows.append({"participant": code, "algorithm": t["algorithm"], "collision": collision, **given})
    d = pd.DataFrame(rows)
    items = d[ITEMS].astype(float)
    for q in REVERSE:
        items[q] = 8 - items[q]
    d["rating"] = items.mean(axis=1)
    alpha = 8 / 7 * (1 - items.var(ddof=1).sum() / items.sum(axis=1).var(ddof=1))
    h3 = got["h3"]
    if abs(h3["cronbach_alpha"] - alpha) > 1e-9:
        raise Failed(f"alpha {h3['cronbach_alpha']} against {alpha}")
    # With no collision in any trial the collision terms are not estimable (ours says so): the
    # model statsmodels can fit is the algorithm's alone.
    formula = "rating ~ C(algorithm, Treatment('control'))"
    if d.collision.nunique() > 1:
        formula += " * collision"
    # Two participants make a flat likelihood, where statsmodels' default optimiser (BFGS) can stop
    # short (here by 8e-4 in the participants' variance): compare with the best of its optimisers,
    # by its own REML likelihood.
    # Two participants and three algorithms leave the residual two degrees of freedom: answers
    # that happen to fit exactly must be refused, not given a zero variance.
    ols = smf.ols(formula.replace("rating ~", "rating ~ C(participant) +"), d).fit()
    if ols.ssr < 1e-12:
        if "residuals have no variance" not in h3["mixed_model"].get("error", ""):
            raise Failed(f"an exact fit was not refused: {h3['mixed_model']}")
        raise Failed("the entered answers fit exactly: choose another seed for them")
    model = smf.mixedlm(formula, d, groups="participant")
    fits = {}
    for method in ["bfgs", "powell", "nm"]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fits[method] = model.fit(method=method)
    best = max(fits, key=lambda m: fits[m].llf)
    fit = fits[best]
    mm = h3["mixed_model"]
    if set(mm["fixed_effects"]) != set(fit.fe_params.index):
        raise Failed(f"terms {sorted(mm['fixed_effects'])} against {list(fit.fe_params.index)}")
    worst = 0.0
    for k in fit.fe_params.index:
        e = mm["fixed_effects"][k]
        worst = max(worst, abs(e["estimate"] - fit.fe_params[k]), abs(e["se"] - fit.bse_fe[k]), abs(e["p"] - fit.pvalues[k]))
    worst = max(worst, abs(mm["group_variance"] - float(fit.cov_re.iloc[0, 0])), abs(mm["residual_variance"] - fit.scale))
    if worst > 1e-4:
        raise Failed(f"the mixed model differs from statsmodels by {worst}")
    report.update({"ratings": len(d), "collisions": int(d.collision.sum()), "alpha": alpha,
                   "formula": formula, "statsmodels_optimiser": best, "largest_difference": worst,
                   "default_optimiser_short_by": float(fit.cov_re.iloc[0, 0] - fits["bfgs"].cov_re.iloc[0, 0]),
                   "not_estimable": mm["not_estimable"], "left_out": got["left_out"]})
    print(json.dumps(report))


if __name__ == "__main__":
    try:
        main()
    except Failed as e:
        print(f"session_browser.py: {e}", file=sys.stderr)
        sys.exit(1)
