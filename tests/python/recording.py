"""Read hrc's recordings with libraries we did not write (PyPI mcap, jsonschema, eclipse-zenoh).

  recording.py check FILE
      Read FILE with mcap's reader, CRCs validated; validate every JSON message against its
      channel's JSON schema. Prints one JSON object: channels (topic, encoding, schema, role,
      messages), metadata records, attachments, and how many messages were validated.

  recording.py subscribe ENDPOINT KEYEXPR IDLE_S OUT
      A zenoh client subscribed to KEYEXPR: prints "ready" once subscribed, then writes every
      sample (key, encoding, payload in hex) as JSON lines to OUT, in arrival order, until no
      sample came for IDLE_S seconds after the first.
"""

import json
import sys
import time


def check(path):
    import jsonschema
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        validators = {}
        for sid, schema in summary.schemas.items():
            if schema.encoding == "jsonschema":
                doc = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(doc)
                validators[sid] = jsonschema.Draft202012Validator(doc)
        validated = 0
        seen = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            seen[channel.id] = seen.get(channel.id, 0) + 1
            if channel.message_encoding == "json":
                doc = json.loads(message.data)
                errors = list(validators[channel.schema_id].iter_errors(doc))
                if errors:
                    raise SystemExit(f"{channel.topic}: {errors[0].message} in {message.data[:200]!r}")
                validated += 1
        channels = []
        for cid, ch in sorted(summary.channels.items()):
            schema = summary.schemas.get(ch.schema_id)
            channels.append({
                "topic": ch.topic,
                "encoding": ch.message_encoding,
                "schema": schema.name if schema else None,
                "role": ch.metadata.get("hrc.role"),
                "messages": counts.get(cid, 0),
                "read": seen.get(cid, 0),
            })
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    print(json.dumps({
        "channels": channels,
        "metadata": metadata,
        "attachments": attachments,
        "validated": validated,
        "messages": summary.statistics.message_count,
    }))


def subscribe(endpoint, keyexpr, idle, out):
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    got = []
    last = [None]

    def on_sample(s):
        got.append({
            "key": str(s.key_expr),
            "encoding": str(s.encoding),
            "payload": s.payload.to_bytes().hex(),
        })
        last[0] = time.monotonic()

    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(keyexpr, on_sample)
        print("ready", flush=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            time.sleep(0.05)
            if last[0] is not None and time.monotonic() - last[0] > idle:
                break
        sub.undeclare()
    with open(out, "w") as f:
        for g in got:
            f.write(json.dumps(g) + "\n")


if __name__ == "__main__":
    if sys.argv[1] == "check":
        check(sys.argv[2])
    elif sys.argv[1] == "subscribe":
        subscribe(sys.argv[2], sys.argv[3], float(sys.argv[4]), sys.argv[5])
    else:
        raise SystemExit(__doc__)
