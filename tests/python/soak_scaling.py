#!/usr/bin/env python3
"""`hrc soak` over a grid of people × goals: docs/benchmarks.md's scaling table.

Runs `hrc soak --json --humans H --goals G --seconds S --history 1` for every pair and prints one
markdown table: tick → command p99, hand → belief p99, belief age p99, ticks answered by no
command, and whether the run meets the three bars of a planner that keeps up at 100 Hz
(tick → command p99 within 2× hand → belief p99, belief age p99 under 20 ms, no tick unanswered).

    python3 tests/python/soak_scaling.py [--hrc target/release/hrc] [--seconds 5]
        [--humans 1,2,4,8,16] [--goals 4,64,256,1024] [--repeat N]
"""
import argparse
import json
import subprocess
import sys


def meets(r):
    # A figure the soak could not compute (no moving command, no belief) is JSON null: not met.
    figures = [r.get(k) for k in ("command_p99_us", "belief_p99_us", "belief_age_p99_ms")]
    if any(f is None for f in figures):
        return False
    cmd, belief, age = figures
    return cmd <= 2 * belief and age < 20.0 and r["ticks_without_command"] == 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hrc", default="target/release/hrc")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--humans", default="1,2,4,8,16")
    ap.add_argument("--goals", default="4,64,256,1024")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each pair")
    args = ap.parse_args()
    humans = [int(h) for h in args.humans.split(",")]
    goals = [int(g) for g in args.goals.split(",")]
    print("| people | goals | tick → command p99 | hand → belief p99 | belief age p99 | unanswered ticks | coalesced / s | meets the bars |")
    print("|---|---|---|---|---|---|---|---|")
    largest = None
    for h in humans:
        for g in goals:
            for _ in range(args.repeat):
                cmd = [args.hrc, "soak", "--json", "--humans", str(h), "--goals", str(g),
                       "--seconds", str(args.seconds), "--history", "1"]
                done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
                if done.returncode != 0:
                    print(f"| {h} | {g} | failed: {done.stderr.strip().splitlines()[-1:]} | | | | | no |")
                    continue
                r = json.loads(done.stdout.strip().splitlines()[-1])
                ok = meets(r)
                if ok and (largest is None or h * g > largest[0] * largest[1]):
                    largest = (h, g)
                ms = lambda v, scale=1e3, digits=2: "—" if v is None else f"{v / scale:.{digits}f} ms"
                print(
                    f"| {h} | {g} | {ms(r['command_p99_us'])} | {ms(r['belief_p99_us'])}"
                    f" | {ms(r['belief_age_p99_ms'], 1, 1)} | {r['ticks_without_command']} of {r['ticks']}"
                    f" | {r['coalesced'] / r['seconds']:.0f} | {'yes' if ok else 'no'} |",
                    flush=True,
                )
    print()
    print(f"largest meeting the bars (people × goals): {largest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
