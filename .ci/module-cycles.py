#!/usr/bin/env python3
"""Files that import each other in a loop, within each crate: a module's `crate::a::b` paths (and
`super::x` siblings) name the file that holds `a::b`, and any cycle in that graph is printed."""
import pathlib, re, sys

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
crates = [p.parent for p in root.glob("**/Cargo.toml") if "target" not in p.parts and "fuzz" not in p.parts]

def strip(text):
    text = re.sub(r"//[^\n]*", "", text)
    return re.sub(r"/\*.*?\*/", "", text, flags=re.S)

def module_of(src, f):
    rel = f.relative_to(src).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return tuple(parts)

bad = 0
for crate in sorted(crates):
    for src in [crate / "src"]:
        if not src.is_dir():
            continue
        files = {module_of(src, f): f for f in src.rglob("*.rs")}
        mods = set(files)
        # names the crate root re-exports: `pub use module::{A, B}` / `pub use module::A`
        reexport = {}
        root_file = files.get(())
        if root_file:
            for g in re.finditer(r"pub use (\w+)::(?:\{([^}]*)\}|(\w+))", strip(root_file.read_text())):
                for name in (g.group(2) or g.group(3)).split(","):
                    name = name.strip().split(" as ")[-1].strip()
                    if name and (g.group(1),) in mods:
                        reexport[name] = (g.group(1),)
        def resolve(path):
            if len(path) >= 1 and path[0] in reexport and (path[0],) not in mods:
                return reexport[path[0]]
            # the longest prefix that is a file's module
            for n in range(len(path), 0, -1):
                if tuple(path[:n]) in mods:
                    return tuple(path[:n])
            return None
        edges = {m: set() for m in mods}
        for m, f in files.items():
            text = strip(f.read_text())
            for g in re.finditer(r"\bcrate((?:::\w+)+)", text):
                t = resolve(g.group(1).strip(":").split("::"))
                if t and t != m and not (len(t) < len(m) and m[:len(t)] == t) and t != ():
                    edges[m].add(t)
            # `use crate::{a, b::c}` groups
            for g in re.finditer(r"\bcrate::\{([^}]*)\}", text):
                for item in g.group(1).split(","):
                    t = resolve(item.strip().split("::"))
                    if t and t != m and t != ():
                        edges[m].add(t)
            for g in re.finditer(r"\bsuper((?:::\w+)+)", text):
                base = list(m[:-1]) if f.stem not in ("mod",) else list(m[:-1])
                t = resolve(base + g.group(1).strip(":").split("::"))
                if t and t != m and t != () and not (m[:len(t)] == t):
                    edges[m].add(t)
        # Tarjan
        index, low, stack, on, out, i = {}, {}, [], set(), [], [0]
        def sc(v):
            index[v] = low[v] = i[0]; i[0] += 1; stack.append(v); on.add(v)
            for w in edges[v]:
                if w not in index:
                    sc(w); low[v] = min(low[v], low[w])
                elif w in on:
                    low[v] = min(low[v], index[w])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop(); on.discard(w); comp.append(w)
                    if w == v: break
                if len(comp) > 1:
                    out.append(comp)
        sys.setrecursionlimit(10000)
        for v in mods:
            if v not in index:
                sc(v)
        for comp in out:
            bad += 1
            names = sorted(str(files[c].relative_to(root)) for c in comp)
            print(f"{crate.relative_to(root) if crate != root else '.'}: {' <-> '.join(names)}")
sys.exit(1 if bad else 0)
