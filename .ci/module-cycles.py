#!/usr/bin/env python3
"""Check the dependencies between the top-level modules of src/: no cycle, and the layers of
docs/design.md (CI fails on either).

A top-level module is `src/X.rs` or the folder `src/X/` (with `src/X.rs` or `src/X/mod.rs`);
`src/X_tests.rs`, a test module that `src/X.rs` includes by `#[path]`, belongs to X;
`src/lib.rs` is the root and belongs to none; `src/bin/` holds the program (its own crate, which
uses the library as `granular::`), outside the layers. X depends on Y when a file of X
names `crate::Y` (in a path or a `use crate::{Y, ...}` group; comments and doc links included,
since a doc link is a dependency of the documentation). Prints every module's dependencies and
every strongly connected component with more than one module, with one file:line per edge.

The layers are the numbered list under the heading `## Layers` of docs/design.md, bottom up,
each item naming its modules in backticks: a module may use modules of its own layer or below
only, and every module must be in one layer. Exit status 1 when there is a cycle, an edge
upwards, or a module in no layer (or in two, or a layer naming no module of src/).
"""
import os
import re
import sys

REPO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
ROOT = os.path.join(REPO, "src")
DESIGN = os.path.join(REPO, "docs", "design.md")


def top_module(rel, modules):
    parts = rel.split(os.sep)
    if len(parts) == 1:
        name = parts[0][:-3]
        if name.endswith("_tests") and name[: -len("_tests")] in modules:
            return name[: -len("_tests")]
        return None if name == "lib" else name
    return None if parts[0] == "bin" else parts[0]


def layers(modules):
    """The layers of docs/design.md, bottom up: (module -> layer index, names, errors)."""
    with open(DESIGN, encoding="utf-8") as fh:
        text = fh.read()
    m = re.search(r"^## Layers\s*$(.*?)(?=^#|\Z)", text, re.M | re.S)
    if not m:
        return {}, [], ["docs/design.md has no `## Layers` section"]
    layer_of, names, errors = {}, [], []
    for item in re.finditer(r"^\d+\.\s+(.*?)(?=^\d+\.\s|\Z)", m.group(1), re.M | re.S):
        body = item.group(1)
        names.append(body.split(":")[0].strip())
        for name in re.findall(r"`([a-z_][a-z0-9_]*)`", body):
            if name not in modules:
                errors.append(f"docs/design.md: layer {len(names)} names `{name}`, no module of src/")
            elif layer_of.get(name, len(names) - 1) != len(names) - 1:
                errors.append(f"docs/design.md: `{name}` is in layers {layer_of[name] + 1} and {len(names)}")
            else:
                layer_of[name] = len(names) - 1
    for name in sorted(modules - set(layer_of)):
        errors.append(f"`{name}` is in no layer of docs/design.md")
    return layer_of, names, list(dict.fromkeys(errors))


def crate_refs(text):
    """Yield (line number, module) for each `crate::X` and each name of `crate::{X, ...}`."""
    for no, line in enumerate(text.splitlines(), 1):
        for m in re.finditer(r"\bcrate::(\{[^}]*\}?|[a-z_][a-z0-9_]*)", line):
            item = m.group(1)
            if item.startswith("{"):
                for name in re.findall(r"(?:^|[{,])\s*([a-z_][a-z0-9_]*)", item):
                    yield no, name
            else:
                yield no, item


def main():
    modules = set()
    for entry in os.listdir(ROOT):
        path = os.path.join(ROOT, entry)
        if os.path.isdir(path):
            if entry != "bin":
                modules.add(entry)
        elif entry.endswith(".rs") and entry != "lib.rs":
            modules.add(entry[:-3])
    modules = {m for m in modules if not (m.endswith("_tests") and m[: -len("_tests")] in modules)}
    edges = {m: {} for m in modules}
    for dirpath, _, files in os.walk(ROOT):
        for f in sorted(files):
            if not f.endswith(".rs"):
                continue
            path = os.path.join(dirpath, f)
            rel = os.path.relpath(path, ROOT)
            src = top_module(rel, modules)
            if src is None:
                continue
            with open(path, encoding="utf-8") as fh:
                for no, dst in crate_refs(fh.read()):
                    if dst in modules and dst != src:
                        edges[src].setdefault(dst, f"src/{rel}:{no}")
    for m in sorted(modules):
        print(f"{m} -> {', '.join(sorted(edges[m])) or '-'}")
    # Tarjan's strongly connected components.
    index, low, stack, on, comps = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(modules):
        if v not in index:
            visit(v)
    status = 0
    if not comps:
        print(f"no cycle among {len(modules)} top-level modules")
    for comp in comps:
        status = 1
        print(f"cycle among {{{', '.join(comp)}}}:")
        for a in comp:
            for b in sorted(edges[a]):
                if b in comp:
                    print(f"  {a} -> {b}  ({edges[a][b]})")
    layer_of, names, errors = layers(modules)
    for e in errors:
        print(e)
    up = [
        (a, b)
        for a in sorted(layer_of)
        for b in sorted(edges[a])
        if b in layer_of and layer_of[b] > layer_of[a]
    ]
    for a, b in up:
        print(
            f"upwards: {a} (layer {layer_of[a] + 1}, {names[layer_of[a]]}) -> {b} "
            f"(layer {layer_of[b] + 1}, {names[layer_of[b]]})  ({edges[a][b]})"
        )
    if errors or up:
        status = 1
    elif layer_of:
        print(f"every dependency within its layer or below ({len(names)} layers, docs/design.md)")
    return status


if __name__ == "__main__":
    sys.exit(main())
