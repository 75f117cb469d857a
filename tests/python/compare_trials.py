"""Two trials.csv files of the same study, trial by trial: how far the second's metrics are from the
first's. Prints the markdown table the README shows for tracked scoring against the ground truth.

  python3 tests/python/compare_trials.py TRUTH/trials.csv TRACKED/trials.csv
"""

import csv
import sys

METRICS = ["collision_time_pct", "min_distance_m", "arm_min_distance_m", "robot_time_s",
           "human_time_s", "idle_time_s", "protective_stop_s"]


def rows(path):
    return {(r.get("seed"), r["participant"], r["algorithm"]): r for r in csv.DictReader(open(path))}


def main(truth_path, other_path):
    truth, other = rows(truth_path), rows(other_path)
    if truth.keys() != other.keys():
        raise SystemExit("the two files hold different trials")
    print("| metric | ground truth, mean | tracked, mean | mean abs. difference per trial | largest |")
    print("|---|---|---|---|---|")
    for m in METRICS:
        d = [abs(float(other[k][m]) - float(truth[k][m])) for k in truth]
        mean = lambda rs: sum(float(rs[k][m]) for k in truth) / len(truth)
        print(f"| {m} | {mean(truth):.3f} | {mean(other):.3f} | {sum(d) / len(d):.3f} | {max(d):.3f} |")
    idle = lambda rs: [float(rs[k]["idle_time_s"]) for k in truth]
    (a, b) = (idle(truth), idle(other))
    print(f"\nidle: {sum(a):.1f} s in {sum(x > 0 for x in a)} trials; tracked {sum(b):.1f} s in "
          f"{sum(x > 0 for x in b)} trials, of {len(a)}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    main(sys.argv[1], sys.argv[2])
