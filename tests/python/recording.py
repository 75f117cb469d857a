"""Read hrc's recordings with libraries we did not write (PyPI mcap, jsonschema, eclipse-zenoh).

  recording.py check FILE
      Read FILE with mcap's reader, CRCs validated; validate every JSON message against its
      channel's JSON schema. Prints one JSON object: channels (topic, encoding, schema, role,
      messages), metadata records, attachments, and how many messages were validated.

      Every JSON schema must also pass Foxglove's JSON-schema parser (a port of its rules below).

  recording.py foxglove-selftest
      The port refuses the shapes Foxglove's parser refuses, and takes the ones it takes.

  recording.py subscribe ENDPOINT KEYEXPR IDLE_S OUT
      A zenoh client subscribed to KEYEXPR: prints "ready" once subscribed, then writes every
      sample (key, encoding, payload in hex) as JSON lines to OUT, in arrival order, until no
      sample came for IDLE_S seconds after the first.
"""

import json
import sys
import time


# Foxglove's JSON-schema parser, as Foxglove Studio's last open-source release and Lichtblick share
# it (parseJsonSchema): ported rule by rule, in our words. A schema it throws on is dropped with its
# channel: Foxglove shows nothing of it.
PRIMITIVES = ("boolean", "string", "number", "integer")


def foxglove_parse(schema, name):
    """The datatypes Foxglove makes of `schema` ({type name: [(field, type, is_array)]}), or
    ValueError where it would throw."""
    datatypes = {}

    def walk(s, type_name, path):
        if s.get("type") != "object":
            raise ValueError(f"{type_name}: expected \"type\": \"object\", got {s.get('type')!r}")
        fields = []
        for field, fs in (s.get("properties") or {}).items():
            where = ".".join(path + [field])
            if isinstance(fs.get("oneOf"), list):
                if all(isinstance(a.get("const"), (int, float)) for a in fs["oneOf"]):
                    fields.append((field, "uint32", False))
                    continue
                raise ValueError(f"{where}: oneOf alternatives must have number values")
            t = fs.get("type")
            if t in ("boolean", "number", "integer"):
                fields.append((field, t, False))
            elif t == "string":
                if fs.get("contentEncoding") not in (None, "base64"):
                    raise ValueError(f"{where}: unsupported contentEncoding")
                fields.append((field, t, False))
            elif t == "object":
                walk(fs, f"{type_name}.{field}", path + [field])
                fields.append((field, f"{type_name}.{field}", False))
            elif t == "array":
                items = fs.get("items") or {}
                it = items.get("type")
                if it in PRIMITIVES:
                    if it == "string" and items.get("contentEncoding") is not None:
                        raise ValueError(f"{where}: unsupported contentEncoding for array item")
                    fields.append((field, it, True))
                elif it == "object":
                    walk(items, f"{type_name}.{field}", path + [field])
                    fields.append((field, f"{type_name}.{field}", True))
                else:
                    raise ValueError(f"{where}: unsupported type {it!r} for array item")
            else:
                raise ValueError(f"{where}: unsupported type {t!r}")
        datatypes[type_name] = fields

    walk(schema, name, [])
    return datatypes


def foxglove_selftest():
    refused = {
        "nullable as anyOf": {"type": "object", "properties": {"a": {"anyOf": [{"type": "number"}, {"type": "null"}]}}},
        "enum with no type": {"type": "object", "properties": {"a": {"enum": ["x", "y"]}}},
        "array of arrays": {"type": "object", "properties": {"a": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}}},
        "type union": {"type": "object", "properties": {"a": {"type": ["number", "null"]}}},
        "root not an object": {"type": "array", "items": {"type": "number"}},
    }
    for why, s in refused.items():
        try:
            foxglove_parse(s, "t")
        except ValueError:
            continue
        raise SystemExit(f"the port took a schema Foxglove refuses: {why}")
    taken = {"type": "object", "properties": {
        "p": {"type": "object", "properties": {"x": {"type": "number"}}},
        "l": {"type": "array", "items": {"type": "object", "properties": {"k": {"type": "string", "enum": ["a"]}}}},
        "n": {"type": "integer", "minimum": 0},
    }}
    foxglove_parse(taken, "t")
    print(json.dumps({"refused": sorted(refused), "taken": 1}))


class Foxglove:
    """Foxglove's well-known schemas, decoded twice: with the classes PyPI foxglove-schemas-protobuf
    publishes, and with the file's own FileDescriptorSet through PyPI mcap-protobuf-support."""

    def __init__(self):
        from mcap_protobuf.decoder import DecoderFactory
        self.factory = DecoderFactory()
        self.decoders = {}
        self.topics = {}

    def decode(self, schema, channel, message):
        import importlib
        name = schema.name.split(".")[-1]
        official = getattr(importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2"), name)()
        official.ParseFromString(message.data)
        if schema.id not in self.decoders:
            self.decoders[schema.id] = self.factory.decoder_for("protobuf", schema)
        own = self.decoders[schema.id](message.data)
        if own.SerializeToString(deterministic=True) != official.SerializeToString(deterministic=True):
            raise SystemExit(f"{channel.topic}: the file's schema and Foxglove's decode differently")
        t = self.topics.setdefault(channel.topic, {"schema": schema.name, "messages": 0})
        t["messages"] += 1
        if name == "SceneUpdate":
            kinds = t.setdefault("primitives", {})
            ids = t.setdefault("entities", set())
            colors = t.setdefault("goal_colors", set())
            for e in official.entities:
                ids.add(e.id.split("/")[0] + ("/separation" if e.id.endswith("/separation") else ""))
                for k in ("cubes", "cylinders", "spheres", "lines", "texts"):
                    n = len(getattr(e, k))
                    if n:
                        kinds[k] = max(kinds.get(k, 0), n)
                for c in e.cubes:
                    colors.add((round(c.color.r, 2), round(c.color.g, 2), round(c.color.b, 2)))
                if e.frame_id != "base_link":
                    raise SystemExit(f"{channel.topic}: entity {e.id} in frame {e.frame_id}")
            t["deletes_all"] = all(d.type == 1 for d in official.deletions) and len(official.deletions) == 1
        elif name == "FrameTransforms":
            t.setdefault("children", set()).update(x.child_frame_id for x in official.transforms)
        elif name == "Log":
            t.setdefault("lines", []).append(official.message)

    def report(self):
        def plain(v):
            if isinstance(v, set):
                return sorted(list(x) if isinstance(x, tuple) else x for x in v)
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            return v
        return plain(self.topics)


def check(path):
    import jsonschema
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        validators = {}
        foxglove_parsed = []
        for sid, schema in summary.schemas.items():
            if schema.encoding == "jsonschema":
                doc = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(doc)
                try:
                    foxglove_parse(doc, schema.name)
                    foxglove_parsed.append(schema.name)
                except ValueError as e:
                    raise SystemExit(f"Foxglove's parser refuses schema {schema.name}: {e}")
                validators[sid] = jsonschema.Draft202012Validator(doc)
        validated = 0
        seen = {}
        foxglove = Foxglove()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            seen[channel.id] = seen.get(channel.id, 0) + 1
            if channel.message_encoding == "protobuf":
                foxglove.decode(schema, channel, message)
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
        "foxglove_parsed": sorted(foxglove_parsed),
        "foxglove": foxglove.report(),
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
    elif sys.argv[1] == "foxglove-selftest":
        foxglove_selftest()
    elif sys.argv[1] == "subscribe":
        subscribe(sys.argv[2], sys.argv[3], float(sys.argv[4]), sys.argv[5])
    else:
        raise SystemExit(__doc__)
