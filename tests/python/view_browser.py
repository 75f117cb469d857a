"""The page of `hrc view` in a real browser: Debian's chromium, driven by PyPI selenium.

Each subcommand opens a running view headless, checks what the page shows, saves screenshots into
--shots, and prints one JSON object of what it measured. It exits non-zero, saying why, when a check
fails. tests/view.rs starts the cell and the views and calls it; docs/benchmarks.md's view cost comes from
`cost` under `hrc soak`.

  live URL --goals N --hrc HRC --connect EP   boxes, belief bars, malformed samples, `hrc estop`
  button URL [--denied URL]                   the e-stop button: confirm, latched, confirm the reset
  scrub URL                                   a recording: scrubbing moves the hand; play advances
  reconnect URL --hrc HRC --router EP         the router killed and started again
  cost URL --seconds S [--soak HRC]           frame times from the Performance API (under `hrc soak`)
  full URL --streams N                        N streams held open: the page says the view is full, then connects once one goes
"""

import argparse
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import time
import urllib.error
import urllib.parse
import urllib.request

# Selenium Manager must download nothing: the browser and its driver are Debian's.
os.environ["SE_OFFLINE"] = "true"
from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

CHROMIUM = os.environ.get("HRC_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("HRC_CHROMEDRIVER", "/usr/bin/chromedriver")


class Failed(Exception):
    pass


def browser(width=1400, height=1150):
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              f"--window-size={width},{height}", "--hide-scrollbars"]:
        opts.add_argument(a)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def js(d, expr):
    return d.execute_script(f"return ({expr});")


def wait_for(what, fn, timeout, every=0.02):
    """Poll `fn` until it returns something truthy; that value, and the seconds it took."""
    start = time.monotonic()
    while True:
        v = fn()
        if v:
            return v, time.monotonic() - start
        if time.monotonic() - start > timeout:
            raise Failed(f"{what}: not within {timeout} s")
        time.sleep(every)


def shot(d, args, name):
    os.makedirs(args.shots, exist_ok=True)
    path = os.path.join(args.shots, name)
    d.save_screenshot(path)
    return path


def page_errors(d):
    return js(d, "window.hrc.errors")


def open_page(d, url):
    d.get(url)
    wait_for("the page's first frames", lambda: js(d, "window.hrc && window.hrc.frames >= 2"), 20)


def post(url, body, content_type="application/json", headers=None):
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                 headers={"Content-Type": content_type, **(headers or {})})
    try:
        with urllib.request.urlopen(req, timeout=15) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode()


def get_json(url):
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


def mode(d, arm="wam"):
    return js(d, f"(document.getElementById('arm-{arm}') || {{dataset: {{}}}}).dataset.mode || ''")


def bars(d, human):
    return js(d, f"[...document.querySelectorAll('#beliefs .bar[data-human=\"{human}\"]')].map(b => Number(b.dataset.p))")


def malformed(connect, cell):
    """Bad samples on the bus, as a broken or hostile client would put them."""
    import zenoh
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as s:
        wire = 3
        nan_hand = bytes([wire, 1, 1]) + struct.pack("<d", 0.0) + struct.pack("<ddd", math.nan, 0, 0) + struct.pack("<f", 1.0)
        for key, payload in [
            (f"hrc/{cell}/human/h9/hand", nan_hand),                       # NaN position
            (f"hrc/{cell}/belief/h9", bytes([wire, 3]) + b"\x01trunc"),    # truncated belief
            (f"hrc/{cell}/belief/h9", bytes([wire + 1, 3, 0])),            # another wire version
            (f"hrc/{cell}/robot/wam/state", b""),                          # empty
            (f"hrc/{cell}/task/events", b"{\"not\": \"postcard\"}"),       # JSON where postcard goes
        ]:
            s.put(key, payload)
        time.sleep(0.5)
    return 5


def live(args):
    d = browser()
    out = {}
    try:
        open_page(d, args.url)
        n, _ = wait_for("every box drawn", lambda: (len(d.find_elements(By.CSS_SELECTOR, "#top .box")) == args.goals) and args.goals, 20)
        out["boxes_top"] = len(d.find_elements(By.CSS_SELECTOR, "#top .box"))
        out["boxes_side"] = len(d.find_elements(By.CSS_SELECTOR, "#side .box"))
        if out["boxes_side"] != args.goals:
            raise Failed(f"the side view draws {out['boxes_side']} boxes, the scene has {args.goals}")
        # The belief bars of every person over a few seconds of the trial: each set sums to 1, and
        # they change.
        people = [f"h{i + 1}" for i in range(args.people)]
        wait_for("a belief of every person", lambda: all(bars(d, h) for h in people), 20)
        seen, worst = set(), 0.0
        end = time.monotonic() + args.watch
        while time.monotonic() < end:
            for h in people:
                b = bars(d, h)
                if b:
                    worst = max(worst, abs(sum(b) - 1.0))
                    seen.add((h, tuple(round(x, 3) for x in b)))
            time.sleep(0.1)
        out["people"] = len(d.find_elements(By.CSS_SELECTOR, "#beliefs .person"))
        out["hands"] = len(d.find_elements(By.CSS_SELECTOR, "#top .hand"))
        if out["people"] != args.people or out["hands"] != args.people:
            raise Failed(f"{out['people']} belief charts and {out['hands']} hands for {args.people} people")
        out["bar_sum_worst_error"] = worst
        out["distinct_bar_sets"] = len(seen)
        if worst > 2e-3:
            raise Failed(f"belief bars sum to 1 ± {worst}")
        if len(seen) < 3:
            raise Failed(f"the belief bars hardly changed: {len(seen)} distinct sets in {args.watch} s")
        out["screenshot"] = shot(d, args, "view-trial.png")
        # Malformed samples are counted and never drawn.
        before = get_json(args.url + "api/frame")["refused"]
        put = malformed(args.connect, args.cell)
        wait_for("the malformed samples counted", lambda: get_json(args.url + "api/frame")["refused"] >= before + put, 5)
        out["refused"] = get_json(args.url + "api/frame")["refused"] - before
        time.sleep(0.5)  # frames after the samples were refused have been drawn
        if d.find_elements(By.CSS_SELECTOR, ".hand[data-human='h9']") or d.find_elements(By.CSS_SELECTOR, ".person[data-human='h9']"):
            raise Failed("a malformed sample reached the page")
        # An observer's page has no e-stop, and its server refuses one.
        if d.find_elements(By.CSS_SELECTOR, "#arms button.estop"):
            raise Failed("the observer's page shows an e-stop button")
        status, text = post(args.url + "api/estop", {"arm": "wam", "action": "engage", "confirm": True})
        if status != 403:
            raise Failed(f"the observer's server answered an e-stop with {status}: {text}")
        # `hrc estop` from elsewhere: the page shows it within 1 s; then the reset, which holds the
        # arm until the resume, and the resume.
        shown = {
            "engage": lambda: mode(d) == "estop",
            "reset": lambda: mode(d) == "awaiting_resume",
            "resume": lambda: mode(d) not in ("", "estop", "awaiting_resume"),
        }
        for action in ["engage", "reset", "resume"]:
            cmd = [args.hrc, "resume" if action == "resume" else "estop",
                   "--connect", args.connect, "--cell", args.cell]
            if action == "reset":
                cmd.append("--reset")
            started = time.monotonic()
            p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            _, took = wait_for(f"the page showing the e-stop {action}", shown[action], 5)
            p.wait(10)
            if p.returncode != 0:
                raise Failed(f"hrc estop {action}: {p.stderr.read().decode()}")
            out[f"estop_{action}_shown_s"] = round(time.monotonic() - started, 3)
            if action == "engage":
                out["estop_banner"] = d.find_element(By.ID, "banner").text
                shot(d, args, "view-estop.png")
            if action == "reset":
                out["reset_why"] = d.find_element(By.CSS_SELECTOR, "#arms .why").text
        if out["estop_engage_shown_s"] > 1.0:
            raise Failed(f"the page showed the e-stop {out['estop_engage_shown_s']} s after `hrc estop`")
        out["page_errors"] = page_errors(d)
        if out["page_errors"]:
            raise Failed(f"the page's script failed {out['page_errors']} times")
    finally:
        d.quit()
    return out


def button(args):
    d = browser()
    out = {}
    try:
        open_page(d, args.url)
        wait_for("the arm's state", lambda: mode(d), 20)
        b, _ = wait_for("the e-stop button", lambda: d.find_elements(By.CSS_SELECTOR, "#arms button.estop"), 5)
        b[0].click()
        wait_for("the confirmation", lambda: d.find_element(By.ID, "confirm").is_displayed(), 3)
        out["confirm_text"] = d.find_element(By.ID, "confirm-text").text
        d.find_element(By.ID, "confirm-no").click()
        time.sleep(0.5)
        if mode(d) == "estop":
            raise Failed("cancelling the confirmation engaged the e-stop")
        d.find_elements(By.CSS_SELECTOR, "#arms button.estop")[0].click()
        wait_for("the confirmation", lambda: d.find_element(By.ID, "confirm").is_displayed(), 3)
        started = time.monotonic()
        d.find_element(By.ID, "confirm-yes").click()
        wait_for("the latched e-stop", lambda: mode(d) == "estop", 3)
        out["engaged_shown_s"] = round(time.monotonic() - started, 3)
        out["banner"] = d.find_element(By.ID, "banner").text
        if "E-STOP LATCHED" not in out["banner"]:
            raise Failed(f"no latched banner: {out['banner']!r}")
        shot(d, args, "view-estop-button.png")
        # A reset needs its own confirmation; cancelled, the e-stop stays latched.
        r, _ = wait_for("the reset button", lambda: d.find_elements(By.CSS_SELECTOR, "#arms button.estop-reset"), 3)
        r[0].click()
        wait_for("the reset's confirmation", lambda: d.find_element(By.ID, "confirm").is_displayed(), 3)
        d.find_element(By.ID, "confirm-no").click()
        time.sleep(0.5)
        if mode(d) != "estop":
            raise Failed("cancelling the reset's confirmation released the e-stop")
        # Without the operator's token the server refuses it, and the arm stays latched.
        status, text = post(args.url + "api/estop", {"arm": "wam", "action": "reset", "confirm": True})
        out["reset_without_token"] = status
        if status != 403:
            raise Failed(f"a reset without the operator's token was answered {status}: {text}")
        d.find_elements(By.CSS_SELECTOR, "#arms button.estop-reset")[0].click()
        wait_for("the reset's confirmation", lambda: d.find_element(By.ID, "confirm").is_displayed(), 3)
        out["reset_text"] = d.find_element(By.ID, "confirm-text").text
        d.find_element(By.ID, "confirm-token").send_keys(args.token)
        d.find_element(By.ID, "confirm-yes").click()
        wait_for("the reset", lambda: mode(d) not in ("", "estop"), 3)
        out["mode_after_reset"] = mode(d)
        if out["mode_after_reset"] != "awaiting_resume":
            raise Failed(f"a reset let the arm go: {out['mode_after_reset']}")
        # The operator's resume, with its own confirmation.
        r, _ = wait_for("the resume button", lambda: d.find_elements(By.CSS_SELECTOR, "#arms button[data-action='resume']"), 3)
        r[0].click()
        wait_for("the resume's confirmation", lambda: d.find_element(By.ID, "confirm").is_displayed(), 3)
        out["resume_text"] = d.find_element(By.ID, "confirm-text").text
        d.find_element(By.ID, "confirm-token").send_keys(args.token)
        d.find_element(By.ID, "confirm-yes").click()
        wait_for("the resume", lambda: mode(d) not in ("", "estop", "awaiting_resume"), 3)
        out["mode_after_resume"] = mode(d)
        if args.denied:
            status, text = post(args.denied + "api/estop", {"arm": "wam", "action": "engage", "confirm": True})
            out["denied"] = {"status": status, "text": text}
            if status != 502 or "did not confirm" not in text:
                raise Failed(f"a view whose user may not stop the arm answered {status}: {text}")
        status, text = post(args.url + "api/estop", {"arm": "wam", "action": "engage", "confirm": True}, "text/plain")
        out["wrong_content_type"] = status
        # A site that points its own name at this address (DNS rebinding) is refused.
        port = args.url.rstrip("/").rsplit(":", 1)[1]
        status, text = post(args.url + "api/estop", {"arm": "wam", "action": "engage", "confirm": True},
                            headers={"Host": f"rebind.example:{port}", "Origin": f"http://rebind.example:{port}"})
        out["rebound"] = status
        if status < 400:
            raise Failed("an e-stop posted as text/plain (what another site's form can send) was taken")
        if mode(d) == "estop":
            raise Failed("the refused request engaged the e-stop")
        out["page_errors"] = page_errors(d)
    finally:
        d.quit()
    return out


def hand_xy(d):
    return js(d, "(() => { const h = document.querySelector('#top .hand'); return h ? [Number(h.getAttribute('cx')), Number(h.getAttribute('cy'))] : null; })()")


def scrub(args):
    d = browser()
    out = {}
    try:
        open_page(d, args.url)
        if not d.find_element(By.ID, "player").is_displayed():
            raise Failed("no player for a recording")
        duration = js(d, "window.hrc.last.playback.duration")
        out["duration_s"] = duration
        positions = []
        for frac in [0.3, 0.7, 0.3]:
            t = round(duration * frac, 2)
            d.execute_script("const s = document.getElementById('scrub'); s.value = arguments[0]; s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change'));", t)
            wait_for(f"the page at {t} s", lambda: abs(js(d, "window.hrc.last.playback.t") - t) < 0.05 and hand_xy(d), 5)
            time.sleep(0.3)
            positions.append(hand_xy(d))
        out["hand_at"] = positions
        if positions[0] == positions[1]:
            raise Failed(f"scrubbing from 30 % to 70 % left the hand where it was: {positions}")
        if positions[0] != positions[2]:
            raise Failed(f"scrubbing back to 30 % drew the hand elsewhere: {positions[0]} then {positions[2]}")
        shot(d, args, "view-recording.png")
        # Play at 2×: the recording's time moves on, about twice the wall time.
        d.execute_script("document.getElementById('speed').value = '2';")
        t0 = js(d, "window.hrc.last.playback.t")
        d.find_element(By.ID, "play").click()
        time.sleep(1.5)
        t1 = js(d, "window.hrc.last.playback.t")
        out["played_s_in_1_5_s"] = round(t1 - t0, 2)
        if not 1.5 < t1 - t0 < 4.5:
            raise Failed(f"playing at 2x for 1.5 s moved {t1 - t0} s")
        out["page_errors"] = page_errors(d)
    finally:
        d.quit()
    return out


def reconnect(args):
    d = browser()
    out = {}
    router = None
    try:
        open_page(d, args.url)
        bus = lambda: d.find_element(By.ID, "bus").text  # noqa: E731
        wait_for("the bus connected", lambda: bus() == "connected", 20)
        clock_fresh = lambda: any(s["key"] == "clock" and s["age"] is not None and s["age"] < 0.5 for s in js(d, "window.hrc.last.streams"))  # noqa: E731
        wait_for("the clock's stream", clock_fresh, 20)
        os.kill(args.router_pid, signal.SIGKILL)
        killed = time.monotonic()
        wait_for("the page saying the bus is lost", lambda: bus().startswith("lost"), 10)
        out["lost_shown_s"] = round(time.monotonic() - killed, 3)
        out["banner"] = d.find_element(By.ID, "banner").text
        shot(d, args, "view-bus-lost.png")
        time.sleep(1.0)
        router = subprocess.Popen([args.hrc, "router", "--listen", args.router], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        restarted = time.monotonic()
        wait_for("the page back on the bus", lambda: bus() == "connected", 30)
        out["connected_again_s"] = round(time.monotonic() - restarted, 3)
        wait_for("the clock's stream again", clock_fresh, 30)
        out["streams_again_s"] = round(time.monotonic() - restarted, 3)
        if d.find_element(By.ID, "banner").is_displayed():
            raise Failed("the bus-lost banner stayed up")
        out["page_errors"] = page_errors(d)
    finally:
        d.quit()
        if router:
            router.terminate()
            router.wait(10)
    return out


def cost(args):
    """The page's frame times, and with --soak the whole soak's report with the view's cost in it."""
    soak = None
    if args.soak:
        addr = args.url.split("//", 1)[1].rstrip("/")
        soak = subprocess.Popen([args.soak, "soak", "--seconds", str(args.seconds), "--view", addr, "--json"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for("the soak's view serving", lambda: soak.poll() is not None or serves(args.url), 120, every=0.5)
        if soak.poll() is not None:
            raise Failed(f"the soak ended before its view served: {soak.stderr.read()}")
    d = browser()
    sample = "{ms: performance.getEntriesByName('hrc-render').map(e => e.duration), parts: window.hrc.partMs, frames: window.hrc.frames, errors: window.hrc.errors, people: window.hrc.last.beliefs.length, goals: window.hrc.last.goals.length}"
    try:
        open_page(d, args.url)
        d.execute_script("performance.clearMeasures('hrc-render'); window.hrc.frames = 0; window.hrc.partMs = {};")
        started = time.monotonic()
        r, took = js(d, sample), 0.0
        while True:
            time.sleep(1.0)
            if soak is None and time.monotonic() - started >= args.seconds:
                break
            try:
                r, took = js(d, sample), time.monotonic() - started
            except Exception:  # the soak stopped its view: the last sample stands
                break
            if soak is not None and soak.poll() is not None:
                break
    finally:
        d.quit()
    ms = sorted(r["ms"])
    pct = lambda q: ms[min(len(ms) - 1, int(q * len(ms)))] if ms else None  # noqa: E731
    out = {"seconds": round(took, 1), "frames_received": r["frames"], "frames_per_s": round(r["frames"] / max(took, 1e-9), 1),
           "renders": len(ms), "render_ms_p50": pct(0.5), "render_ms_p99": pct(0.99), "render_ms_max": ms[-1] if ms else None,
           "people": r["people"], "goals": r["goals"], "page_errors": r["errors"],
           "part_ms_mean": {k: round(v / max(len(ms), 1), 2) for k, v in r["parts"].items()}}
    if soak is not None:
        stdout, stderr = soak.communicate(timeout=300)
        if soak.returncode != 0:
            raise Failed(f"the soak failed: {stderr}")
        out["soak"] = json.loads(stdout)
    return out


def full(args):
    """As many event streams as the view serves, held by raw sockets: the page is refused (503), says
    so, and connects by itself once one of them goes."""
    netloc = urllib.parse.urlsplit(args.url).netloc
    host, port = netloc.rsplit(":", 1)
    held = []
    d = None
    out = {}
    try:
        for i in range(args.streams):
            s = socket.create_connection((host, int(port)), timeout=10)
            s.sendall(f"GET /events HTTP/1.1\r\nHost: {netloc}\r\n\r\n".encode())
            status = s.recv(4096).split(b"\r\n", 1)[0]
            if b" 200 " not in status:
                raise Failed(f"stream {i}: {status!r}")
            held.append(s)
        d = browser()
        d.get(args.url)
        link = lambda: d.find_element(By.ID, "link").text  # noqa: E731
        wait_for("the page saying the view is full", lambda: link() == "view full, retrying", 10)
        out["full_shown"] = link()
        if js(d, "window.hrc.frames") != 0:
            raise Failed("frames reached a page that was refused")
        held.pop().close()
        left = time.monotonic()
        # The server finds the socket gone at its next frame; the page asks again 5 s after its refusal.
        wait_for("the page connected once a stream went", lambda: link() == "connected" and js(d, "window.hrc.frames >= 2"), 15)
        out["connected_after_s"] = round(time.monotonic() - left, 3)
        out["page_errors"] = page_errors(d)
    finally:
        if d:
            d.quit()
        for s in held:
            s.close()
    return out


def serves(url):
    try:
        with urllib.request.urlopen(url + "info", timeout=1) as r:
            return r.status == 200
    except Exception:
        return False


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ["live", "button", "scrub", "reconnect", "cost", "full"]:
        p = sub.add_parser(name)
        p.add_argument("url")
        p.add_argument("--shots", default="target/screenshots")
        p.add_argument("--cell", default="cell1")
        if name == "live":
            p.add_argument("--goals", type=int, required=True)
            p.add_argument("--hrc", required=True)
            p.add_argument("--connect", required=True)
            p.add_argument("--watch", type=float, default=4.0)
            p.add_argument("--people", type=int, default=1)
        if name == "button":
            p.add_argument("--denied")
            p.add_argument("--token", required=True)
        if name == "reconnect":
            p.add_argument("--hrc", required=True)
            p.add_argument("--router", required=True)
            p.add_argument("--router-pid", type=int, required=True)
        if name == "full":
            p.add_argument("--streams", type=int, required=True)
        if name == "cost":
            p.add_argument("--seconds", type=float, default=10.0)
            p.add_argument("--soak", metavar="HRC", help="run `HRC soak --view` and watch its view")
    args = ap.parse_args()
    if not args.url.endswith("/"):
        args.url += "/"
    if getattr(args, "denied", None) and not args.denied.endswith("/"):
        args.denied += "/"
    try:
        out = globals()[args.cmd](args)
    except Failed as e:
        print(f"view_browser {args.cmd}: {e}", file=sys.stderr)
        sys.exit(1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
