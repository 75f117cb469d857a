"""ROS 2 peers of the cell, with no ROS install: rmw_zenoh's keys, attachments and liveliness tokens
spoken through eclipse-zenoh, messages through PyPI rosbags (CDR and RIHS01 hashes for the Jazzy
types). Driven by tests/ros2.rs.

  graph EP --seconds S        find the publishers by their @ros2_lv tokens, check every key's hash
                              against rosbags', decode what they send, check attachments: JSON out
  tracker EP --track CSV      a ROS 2 body tracker: the track as geometry_msgs/PointStamped on
                              /hrc/tracker/{human}/hand, stamped with the track's times; --bad
                              first sends one sample of every kind of bad input (and one good
                              one) on --bad-human's topic
  node EP --config FILE [--user ros2 --password-file F] --seconds S
                              a ROS 2 node's session from FILE (rmw_zenoh's session config, as
                              ZENOH_SESSION_CONFIG_URI names it), connected to EP and logged in as
                              the user with F's password, as ZENOH_CONFIG_OVERRIDE would: the routers it reached,
                              the graph (nodes, publishers, subscriptions) and the samples of every
                              publisher it heard, decoded by rosbags: JSON out
  arm EP --initial q1,..,q7   a stand-in ros2_control arm: JointState on /joint_states, positions
                              taken from /forward_position_controller/commands (it goes where it is
                              told, as a position controller does); SIGUSR1 stops its joint
                              states (stale); SIGTERM prints what it received as JSON
"""

import argparse
import json
import math
import signal
import struct
import sys
import threading
import time

import numpy as np
import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
QOS = "::,10:,:,:,,"


def session(ep):
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([ep]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def dds(typename):
    pkg, kind, name = typename.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def undds(dds_name):
    pkg, kind, _, name = dds_name.split("::")
    return f"{pkg}/{kind}/{name[:-1]}"


def key(domain, topic, typename, hash_=None):
    return f"{domain}/{topic.strip('/')}/{dds(typename)}/{hash_ or TS.hash_rihs01(typename)}"


def attachment(seq, gid, ts_ns=None):
    ts_ns = time.time_ns() if ts_ns is None else ts_ns
    return struct.pack("<qqB", seq, ts_ns, 16) + gid


def parse_attachment(b):
    if b is None or len(b) != 33 or b[16] != 16:
        return None
    seq, ts_ns, _ = struct.unpack("<qqB", b[:17])
    return seq, ts_ns, b[17:]


class Node:
    """A ROS 2 node's tokens on a zenoh session, as rmw_zenoh declares them."""

    def __init__(self, z, domain, namespace, name):
        self.z, self.domain, self.ns, self.name = z, domain, namespace or "/", name
        self.zid = str(z.info.zid())
        self.next = 1
        self.tokens = [z.liveliness().declare_token(self.prefix(0, "NN"))]

    def prefix(self, eid, kind):
        ns = self.ns.replace("/", "%")
        return f"@ros2_lv/{self.domain}/{self.zid}/0/{eid}/{kind}/%/{ns}/{self.name}"

    def token(self, kind, topic, typename):
        eid, self.next = self.next, self.next + 1
        t = (f"{self.prefix(eid, kind)}/{topic.replace('/', '%')}/{dds(typename)}/"
             f"{TS.hash_rihs01(typename)}/{QOS}")
        self.tokens.append(self.z.liveliness().declare_token(t))
        return t

    def publisher(self, topic, typename):
        pub = self.z.declare_publisher(key(self.domain, topic, typename))
        gid = xxhash.xxh3_128_digest(self.token("MP", topic, typename).encode())[::-1]
        return Publisher(pub, gid, typename)


class Publisher:
    def __init__(self, pub, gid, typename):
        self.pub, self.gid, self.typename, self.seq = pub, gid, typename, 0

    def put(self, msg):
        self.seq += 1
        self.pub.put(bytes(TS.serialize_cdr(msg, self.typename)),
                     attachment=attachment(self.seq, self.gid))


def stamp(t):
    sec = math.floor(t)
    ns = round((t - sec) * 1e9)
    if ns >= 1_000_000_000:
        sec, ns = sec + 1, ns - 1_000_000_000
    return TS.types["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=int(ns))


def header(t, frame):
    return TS.types["std_msgs/msg/Header"](stamp=stamp(t), frame_id=frame)


def point_stamped(t, frame, x, y, z):
    P = TS.types["geometry_msgs/msg/Point"]
    return TS.types["geometry_msgs/msg/PointStamped"](header=header(t, frame), point=P(x=x, y=y, z=z))


def graph(args):
    """Publishers by token, their hashes, their samples and attachments."""
    z = session(args.endpoint)
    tokens = []
    deadline = time.time() + args.wait
    while time.time() < deadline:
        tokens = [str(r.ok.key_expr) for r in z.liveliness().get(f"@ros2_lv/{args.domain}/**") if r.ok]
        pubs = [t for t in tokens if t.split("/")[5] == "MP"]
        if len(pubs) >= args.min_publishers:
            break
        time.sleep(0.2)
    nodes, publishers = [], []
    for t in tokens:
        f = t.split("/")
        if f[5] == "NN":
            nodes.append({"namespace": f[7].replace("%", "/"), "name": f[8]})
        elif f[5] == "MP":
            typename = undds(f[10])
            publishers.append({
                "token": t, "node": f[8], "topic": f[9].replace("%", "/"), "type": typename,
                "hash": f[11], "qos": f[12], "hash_ok": f[11] == TS.hash_rihs01(typename),
            })
    topics = {}
    subs = []
    lock = threading.Lock()
    for p in publishers:
        if not p["hash_ok"]:
            continue
        gid = xxhash.xxh3_128_digest(p["token"].encode())[::-1]
        st = topics.setdefault(p["topic"], {"type": p["type"], "count": 0, "decoded": 0,
                                            "seq_increasing": True, "gid_ok": True,
                                            "attachments_ok": True, "last": None})

        def on(sample, st=st, p=p, gid=gid):
            with lock:
                st["count"] += 1
                a = parse_attachment(sample.attachment.to_bytes() if sample.attachment else None)
                if a is None:
                    st["attachments_ok"] = False
                    return
                seq, _, g = a
                if g != gid:
                    st["gid_ok"] = False
                prev = st.get("seq")
                if prev is not None and seq <= prev:
                    st["seq_increasing"] = False
                st["seq"] = seq
                try:
                    m = TS.deserialize_cdr(sample.payload.to_bytes(), p["type"])
                    st["decoded"] += 1
                    st["last"] = plain(m)
                except Exception as e:  # noqa: BLE001 - reported, and the test fails on it
                    st["error"] = repr(e)
        subs.append(z.declare_subscriber(key(args.domain, p["topic"], p["type"]), on))
    time.sleep(args.seconds)
    with lock:
        out = {"nodes": nodes, "publishers": publishers, "topics": topics}
        print(json.dumps(out))
    z.close()


def node(args):
    """A ROS 2 node's session, from rmw_zenoh's config: what it reaches, sees and hears."""
    conf = zenoh.Config.from_file(args.config)
    # As ZENOH_CONFIG_OVERRIDE='connect/endpoints=[...];transport/auth/usrpwd/user="ros2";...'.
    conf.insert_json5("connect/endpoints", json.dumps([args.endpoint]))
    if args.password_file:
        with open(args.password_file) as f:
            conf.insert_json5("transport/auth/usrpwd/user", json.dumps(args.user))
            conf.insert_json5("transport/auth/usrpwd/password", json.dumps(f.read().strip()))
    out = {"routers": [], "nodes": [], "publishers": [], "subscriptions": [], "topics": {}}
    try:
        z = zenoh.open(conf)
    except zenoh.ZError as e:
        # A client the router refuses (no login) reaches nothing: it cannot even open.
        out["error"] = str(e)
        print(json.dumps(out))
        return
    deadline = time.time() + args.seconds
    tokens = []
    def names(kind):
        return {t.split("/")[9].replace("%", "/") for t in tokens if t.split("/")[5] == kind}
    while time.time() < deadline:
        out["routers"] = [str(r) for r in z.info.routers_zid()]
        tokens = [str(r.ok.key_expr) for r in z.liveliness().get(f"@ros2_lv/{args.domain}/**", timeout=1.0) if r.ok]
        # Until everything asked for is in the graph (the bridge makes a publisher on first use).
        if set(args.expect_publisher) <= names("MP") and set(args.expect_subscription) <= names("MS") \
                and (args.expect_publisher or args.expect_subscription or tokens):
            break
        time.sleep(0.3)
    for t in tokens:
        f = t.split("/")
        if f[5] == "NN":
            out["nodes"].append(f"{f[7].replace('%', '/')}/{f[8]}".replace("//", "/"))
        elif f[5] in ("MP", "MS"):
            entry = {"topic": f[9].replace("%", "/"), "type": undds(f[10]), "hash": f[11]}
            out["publishers" if f[5] == "MP" else "subscriptions"].append(entry)
    lock = threading.Lock()
    subs = []
    for p in out["publishers"]:
        if p["hash"] != TS.hash_rihs01(p["type"]):
            continue
        st = out["topics"].setdefault(p["topic"], {"count": 0, "decoded": 0, "attachments_ok": True})

        def on(sample, st=st, p=p):
            with lock:
                st["count"] += 1
                if parse_attachment(sample.attachment.to_bytes() if sample.attachment else None) is None:
                    st["attachments_ok"] = False
                TS.deserialize_cdr(sample.payload.to_bytes(), p["type"])
                st["decoded"] += 1
        subs.append(z.declare_subscriber(key(args.domain, p["topic"], p["type"]), on))
    time.sleep(max(0.0, min(3.0, deadline - time.time())) if subs else 0)
    with lock:
        print(json.dumps(out))
    z.close()


def plain(m):
    if isinstance(m, np.ndarray):
        return m.tolist()
    if isinstance(m, list):
        return [plain(x) for x in m]
    if hasattr(m, "__dataclass_fields__"):
        return {k: plain(getattr(m, k)) for k in m.__dataclass_fields__ if k != "__msgtype__"}
    return m


def tracker(args):
    z = session(args.endpoint)
    node = Node(z, args.domain, "/hrc", "tracker")
    topic = f"/hrc/tracker/{args.human}/hand"
    typename = "geometry_msgs/msg/PointStamped"
    pub = node.publisher(topic, typename)
    rows = []
    with open(args.track) as f:
        for line in f:
            line = line.strip()
            if not line or line[0].isalpha() or line.startswith("#"):
                continue
            rows.append([float(v) for v in line.split(",")[:4]])
    time.sleep(args.settle)
    bad = 0
    if args.bad:
        good = bytes(TS.serialize_cdr(point_stamped(0.0, args.frame, 0.1, 0.1, 0.0), typename))
        nan = bytes(TS.serialize_cdr(point_stamped(0.0, args.frame, float("nan"), 0.1, 0.0), typename))
        wrong_frame = bytes(TS.serialize_cdr(point_stamped(0.0, "camera", 0.1, 0.1, 0.0), typename))
        # On another person's topic: the one good sample among them must not join this person's track.
        bad_topic = f"/hrc/tracker/{args.bad_human}/hand"
        raw = z.declare_publisher(key(args.domain, bad_topic, typename))
        wrong_hash = z.declare_publisher(key(args.domain, bad_topic, typename, "RIHS01_" + "0" * 64))
        g = b"\x42" * 16
        raw.put(good[:9], attachment=attachment(1_000, g))               # truncated CDR
        wrong_hash.put(good, attachment=attachment(1_001, g))            # another type's hash
        raw.put(nan, attachment=attachment(1_002, g))                    # NaN
        raw.put(good)                                                    # no attachment
        raw.put(good, attachment=b"\x01\x02\x03")                        # a short attachment
        raw.put(good, attachment=attachment(1_003, g))                   # good: 1003
        raw.put(good, attachment=attachment(1_003, g))                   # repeated
        raw.put(good, attachment=attachment(999, g))                     # out of order
        raw.put(wrong_frame, attachment=attachment(1_004, g))            # wrong frame
        # A body tracker's PoseStamped on the same topic: one good, one NaN orientation.
        pose_t = "geometry_msgs/msg/PoseStamped"
        PS, Pose, Q = (TS.types[pose_t], TS.types["geometry_msgs/msg/Pose"],
                       TS.types["geometry_msgs/msg/Quaternion"])
        P = TS.types["geometry_msgs/msg/Point"]
        pose = z.declare_publisher(key(args.domain, bad_topic, pose_t))
        for seq, w in [(1, 1.0), (2, float("nan"))]:
            m = PS(header=header(0.1, args.frame),
                   pose=Pose(position=P(x=0.2, y=0.1, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.0, w=w)))
            pose.put(bytes(TS.serialize_cdr(m, pose_t)), attachment=attachment(seq, b"\x43" * 16))
        bad = 9
        time.sleep(0.2)
    t0, w0 = rows[0][0], time.time()
    for t, x, y, zz in rows:
        due = w0 + (t - t0) / args.speed
        time.sleep(max(0.0, due - time.time()))
        pub.put(point_stamped(t, args.frame, x, y, zz))
    time.sleep(0.3)
    print(json.dumps({"sent": len(rows), "bad": bad}))
    z.close()


def arm(args):
    z = session(args.endpoint)
    node = Node(z, args.domain, "/", "standin_arm")
    joints = [f"wam_j{j}" for j in range(1, 8)]
    q = [float(v) for v in args.initial.split(",")]
    assert len(q) == 7
    states = node.publisher("/joint_states", "sensor_msgs/msg/JointState")
    lock = threading.Lock()
    got = {"commands": 0, "bad_commands": 0, "silenced_at": None, "last_command": None,
           "commands_after_silence": 0}
    target = list(q)

    def on_command(sample):
        try:
            m = TS.deserialize_cdr(sample.payload.to_bytes(), "std_msgs/msg/Float64MultiArray")
            data = list(m.data)
            ok = len(data) == 7 and all(math.isfinite(v) for v in data)
        except Exception:  # noqa: BLE001 - counted
            ok = False
        with lock:
            if not ok or parse_attachment(sample.attachment.to_bytes() if sample.attachment else None) is None:
                got["bad_commands"] += 1
                return
            got["commands"] += 1
            now = time.time()
            got["last_command"] = now
            if got["silenced_at"] is not None:
                got["commands_after_silence"] += 1
                got["last_after_silence_s"] = now - got["silenced_at"]
            target[:] = data

    cmd_topic = "/forward_position_controller/commands"
    sub = z.declare_subscriber(key(args.domain, cmd_topic, "std_msgs/msg/Float64MultiArray"), on_command)
    node.token("MS", cmd_topic, "std_msgs/msg/Float64MultiArray")
    silenced = threading.Event()
    done = threading.Event()
    signal.signal(signal.SIGUSR1, lambda *_: silenced.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    signal.signal(signal.SIGINT, lambda *_: done.set())
    JS = TS.types["sensor_msgs/msg/JointState"]
    period = 1.0 / args.rate
    limits = [float(v) for v in args.velocity_limits.split(",")]
    assert len(limits) == 7
    prev, prev_t = list(q), time.time()
    t0 = prev_t
    bad_sent = not args.bad
    while not done.is_set():
        time.sleep(period)
        now = time.time()
        with lock:
            if silenced.is_set() and got["silenced_at"] is None:
                got["silenced_at"] = now
            cur = list(target)
        if silenced.is_set():
            continue
        if not bad_sent and got["commands"] > 0:
            # Once the driver is listening (it commands): one joint state of every kind of bad input.
            bad_states(z, args.domain, joints, states)
            bad_sent = True
        # Time and velocities on the cell's clock, which runs --time-scale times wall time, as a
        # simulator's do under use_sim_time: the stamps too.
        dt = (now - prev_t) * args.time_scale
        # Toward the target no faster than the joints' limits, as an arm goes (commands that come
        # in a burst after a delay are caught up with, not jumped to).
        cur = [p + max(-lim * dt, min(lim * dt, c - p)) for c, p, lim in zip(cur, prev, limits)]
        vel = [(c - p) / dt for c, p in zip(cur, prev)] if dt > 0 else [0.0] * 7
        prev, prev_t = cur, now
        states.put(JS(header=header(t0 + (now - t0) * args.time_scale, "base_link"), name=joints,
                      position=np.array(cur, dtype=np.float64),
                      velocity=np.array(vel, dtype=np.float64),
                      effort=np.array([], dtype=np.float64)))
    with lock:
        out = dict(got)
    print(json.dumps(out), flush=True)
    del sub
    z.close()


def bad_states(z, domain, joints, states):
    """One joint state of every kind of bad input, on the arm's own key and as the arm's publisher
    (its GID, sequence numbers after its own): each is refused for what it is, not for its GID."""
    typename = "sensor_msgs/msg/JointState"
    JS = TS.types["sensor_msgs/msg/JointState"]

    def js(pos, names=joints):
        return bytes(TS.serialize_cdr(JS(header=header(time.time(), "base_link"), name=names,
                                         position=np.array(pos, dtype=np.float64),
                                         velocity=np.array([], dtype=np.float64),
                                         effort=np.array([], dtype=np.float64)), typename))
    raw = z.declare_publisher(key(domain, "/joint_states", typename))
    wrong_hash = z.declare_publisher(key(domain, "/joint_states", typename, "RIHS01_" + "1" * 64))
    g, n = states.gid, states.seq
    states.seq += 10
    raw.put(js([0.0] * 7)[:20], attachment=attachment(n + 1, g))
    wrong_hash.put(js([0.0] * 7), attachment=attachment(n + 2, g))
    raw.put(js([float("nan")] * 7), attachment=attachment(n + 3, g))
    raw.put(js([0.0] * 7))
    raw.put(js([0.0] * 6, joints[:6]), attachment=attachment(n + 4, g))
    # Not one numbered out of order as the arm's publisher: that latches a fault (a forged GID),
    # which services/arm-driver/src/plausible.rs's test shows.


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("graph")
    g.add_argument("endpoint")
    g.add_argument("--domain", type=int, default=0)
    g.add_argument("--seconds", type=float, default=3.0)
    g.add_argument("--wait", type=float, default=10.0)
    g.add_argument("--min-publishers", type=int, default=4)
    t = sub.add_parser("tracker")
    t.add_argument("endpoint")
    t.add_argument("--domain", type=int, default=0)
    t.add_argument("--track", required=True)
    t.add_argument("--human", default="h1")
    t.add_argument("--frame", default="base_link")
    t.add_argument("--speed", type=float, default=1.0)
    t.add_argument("--settle", type=float, default=1.0)
    t.add_argument("--bad", action="store_true")
    t.add_argument("--bad-human", default="h9")
    n = sub.add_parser("node")
    n.add_argument("endpoint")
    n.add_argument("--domain", type=int, default=0)
    n.add_argument("--config", required=True)
    n.add_argument("--password-file")
    n.add_argument("--user", default="ros2")
    n.add_argument("--seconds", type=float, default=6.0)
    n.add_argument("--expect-publisher", action="append", default=[])
    n.add_argument("--expect-subscription", action="append", default=[])
    a = sub.add_parser("arm")
    a.add_argument("endpoint")
    a.add_argument("--domain", type=int, default=0)
    a.add_argument("--initial", required=True)
    a.add_argument("--rate", type=float, default=200.0)
    a.add_argument("--time-scale", type=float, default=1.0)
    a.add_argument("--velocity-limits", default="0.75,0.75,2.0,2.0,2.5,2.5,2.5")
    a.add_argument("--bad", action="store_true")
    args = ap.parse_args()
    {"graph": graph, "tracker": tracker, "node": node, "arm": arm}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
