"""A client we did not write the library of: eclipse-zenoh from PyPI.

It plays an external hand tracker for person `py` (JSON on hrc/{cell}/tracker/py/hand, a straight
reach toward box3 at 30 Hz), then queries that person's belief from intent with ?format=json and
checks it is a distribution that favours box3. Exit status 0 on success.
"""
import json
import sys
import time

import zenoh

endpoint, cell = sys.argv[1], sys.argv[2]
conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")

start, box3 = (1.05, 0.0, -0.25), (0.63, 0.10, -0.30)
with zenoh.open(conf) as session:
    key = f"hrc/{cell}/tracker/py/hand"
    for k in range(31):
        s = k / 30
        x, y, z = (start[i] + (box3[i] - start[i]) * s for i in range(3))
        session.put(key, json.dumps({"t": k / 30, "x": x, "y": y, "z": z, "confidence": 0.9}))
        time.sleep(1 / 30)
    # Dwell at the box a little: the belief settles on it.
    for k in range(31, 46):
        session.put(key, json.dumps({"t": k / 30, "x": box3[0], "y": box3[1], "z": box3[2]}))
        time.sleep(1 / 30)

    belief = None
    for _ in range(50):
        for reply in session.get(f"hrc/{cell}/belief/py?format=json", timeout=2.0):
            if reply.ok is not None:
                assert str(reply.ok.encoding).startswith("application/json"), reply.ok.encoding
                belief = json.loads(reply.ok.payload.to_string())
        if belief is not None and belief["body"]["hand_seq"] >= 40:
            break
        time.sleep(0.1)
    if belief is None:
        print("python client: no belief for py", file=sys.stderr)
        sys.exit(1)
    goals = {g["goal"]: g["p"] for g in belief["body"]["goals"]}
    total = sum(goals.values())
    best = max(goals, key=goals.get)
    print(f"python client: belief of py after hand sample {belief['body']['hand_seq']}: {goals}")
    if abs(total - 1.0) > 1e-9 or best != "box3" or goals["box3"] < 0.9:
        print(f"python client: unexpected belief (sum {total}, best {best})", file=sys.stderr)
        sys.exit(1)
print("python client: ok")
