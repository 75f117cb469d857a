"""A Foxglove WebSocket client of `hrc view --foxglove`, with libraries we did not write: PyPI
websockets speaks the protocol (subprotocol foxglove.websocket.v1, as Lichtblick and Foxglove Studio
offer it), PyPI foxglove-schemas-protobuf decodes the scene.

  foxglove_client.py watch URL --seconds S [--stats URL]
      Connect, read serverInfo and the advertisements, subscribe to the scene, the transforms, the
      events and every belief, and count and decode what comes for S seconds. Meanwhile a second
      client sends garbage, and a third subscribes to everything and stops reading (a small receive
      buffer, so its stall shows soon): both should be dropped without slowing the first. Prints
      one JSON object.
"""

import argparse
import asyncio
import base64
import json
import os
import socket
import struct
import threading
import time

from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from websockets.asyncio.client import connect

PROTOCOL = "foxglove.websocket.v1"


def raw_client(url, first_frame):
    """A client on a plain socket: the upgrade, then one masked text frame; the socket."""
    host, port = url.removeprefix("ws://").split(":")
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect((host, int(port)))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
               f"Sec-WebSocket-Protocol: {PROTOCOL}\r\n\r\n").encode())
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = s.recv(1)
        if not chunk:
            raise SystemExit("the server closed during the handshake")
        head += chunk
    if not head.startswith(b"HTTP/1.1 101"):
        raise SystemExit(f"no upgrade: {head!r}")
    mask = os.urandom(4)
    body = bytes(b ^ mask[i % 4] for i, b in enumerate(first_frame))
    n = len(first_frame)
    hdr = bytes([0x81, 0x80 | n]) if n < 126 else bytes([0x81, 0x80 | 126]) + struct.pack(">H", n)
    s.sendall(hdr + mask + body)
    return s


def closed_within(s, seconds):
    """Whether the server closes `s` within `seconds` (reading what it sends meanwhile)."""
    s.settimeout(0.2)
    deadline = time.time() + seconds
    while time.time() < deadline:
        try:
            if not s.recv(65536):
                return True
        except socket.timeout:
            continue
        except OSError:
            return True
    return False


async def watch(url, seconds, stats):
    out = {"channels": {}, "scene": {"messages": 0, "entities": {}}, "tf": set(), "beliefs": {},
           "events": [], "garbage_dropped": None, "stalled_dropped": None}
    async with connect(url, subprotocols=[PROTOCOL], max_size=None) as ws:
        out["subprotocol"] = ws.subprotocol
        info = json.loads(await ws.recv())
        out["server"] = {"op": info["op"], "name": info.get("name"), "capabilities": info.get("capabilities")}
        channels = {}
        subscribed = {}
        deadline = time.time() + seconds
        sub_id = 0
        stall = None
        started_stall = None
        scene_times = []

        async def subscribe_new():
            nonlocal sub_id
            subs = []
            for cid, ch in channels.items():
                t = ch["topic"]
                if cid in subscribed.values():
                    continue
                if t in ("/hrc/scene", "/hrc/tf", "/hrc/events") or t.startswith("/hrc/belief/"):
                    sub_id += 1
                    subscribed[sub_id] = cid
                    subs.append({"id": sub_id, "channelId": cid})
            if subs:
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

        while time.time() < deadline:
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except asyncio.TimeoutError:
                msg = None
            if isinstance(msg, str):
                m = json.loads(msg)
                if m["op"] == "advertise":
                    for ch in m["channels"]:
                        channels[ch["id"]] = ch
                        out["channels"][ch["topic"]] = {"encoding": ch["encoding"], "schemaName": ch["schemaName"],
                                                        "schemaEncoding": ch.get("schemaEncoding")}
                    await subscribe_new()
            elif isinstance(msg, bytes) and msg[0] == 1:
                sid, _log_time = struct.unpack_from("<IQ", msg, 1)
                payload = msg[13:]
                topic = channels[subscribed[sid]]["topic"]
                if topic == "/hrc/scene":
                    s = SceneUpdate()
                    s.ParseFromString(payload)
                    out["scene"]["messages"] += 1
                    scene_times.append(time.time())
                    for e in s.entities:
                        kind = e.id.split("/")[0] + ("/separation" if e.id.endswith("/separation") else "")
                        out["scene"]["entities"][kind] = out["scene"]["entities"].get(kind, 0) + 1
                elif topic == "/hrc/tf":
                    f = FrameTransforms()
                    f.ParseFromString(payload)
                    out["tf"].update(t.child_frame_id for t in f.transforms)
                elif topic.startswith("/hrc/belief/"):
                    b = json.loads(payload)
                    rec = out["beliefs"].setdefault(topic, {"messages": 0})
                    rec["messages"] += 1
                    rec["last"] = b
                elif topic == "/hrc/events":
                    out["events"].append(len(payload))
            # Once the scene flows, the two bad clients start; the watch goes on meanwhile.
            if stall is None and out["scene"]["messages"] >= 5:
                started_stall = time.time()
                garbage = raw_client(url, b"this is not json")
                stall_sub = json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": i + 1, "channelId": cid} for i, cid in enumerate(channels)]}).encode()
                stall = raw_client(url, stall_sub)
                results = {}
                threading.Thread(target=lambda: results.__setitem__("garbage", closed_within(garbage, 5)),
                                 daemon=True).start()
                # The stalled client reads nothing at all: the test only asks, at the end, whether
                # the server has closed it.
        if stall is not None:
            during = [t for t in scene_times if t >= started_stall]
            out["scene"]["rate_while_bad_clients"] = len(during) / max(time.time() - started_stall, 1e-9)
        out["scene"]["rate"] = len(scene_times) / seconds
    # The good client has gone; now the stalled one may be read, to see the server closed it.
    if stall is not None:
        out["garbage_dropped"] = results.get("garbage")
        out["stalled_dropped"] = closed_within(stall, 5)
    out["tf"] = sorted(out["tf"])
    if stats:
        import urllib.request
        # The server's own counts, once the bad clients' fate is settled.
        with urllib.request.urlopen(stats, timeout=10) as r:
            out["stats"] = json.loads(r.read())
    print(json.dumps(out))


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("watch")
    w.add_argument("url")
    w.add_argument("--seconds", type=float, default=10)
    w.add_argument("--stats", help="the view's /api/stats URL, read at the end")
    args = ap.parse_args()
    asyncio.run(watch(args.url, args.seconds, args.stats))


if __name__ == "__main__":
    main()
