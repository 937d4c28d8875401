#!/usr/bin/env python3
"""Report dependency cycles between the top-level modules of src/ (CI fails on any).

A top-level module is `src/X.rs` or the folder `src/X/` (with `src/X.rs` or `src/X/mod.rs`);
`src/lib.rs` and `src/main.rs` are the roots and belong to none. X depends on Y when a file of X
names `crate::Y` (in a path or a `use crate::{Y, ...}` group; comments and doc links included,
since a doc link is a dependency of the documentation). Prints every module's dependencies and
every strongly connected component with more than one module, with one file:line per edge.
Exit status 1 when there is a cycle.
"""
import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")


def top_module(rel):
    parts = rel.split(os.sep)
    if len(parts) == 1:
        name = parts[0][:-3]
        return None if name in ("lib", "main") else name
    return parts[0]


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
            modules.add(entry)
        elif entry.endswith(".rs") and entry not in ("lib.rs", "main.rs"):
            modules.add(entry[:-3])
    edges = {m: {} for m in modules}
    for dirpath, _, files in os.walk(ROOT):
        for f in sorted(files):
            if not f.endswith(".rs"):
                continue
            path = os.path.join(dirpath, f)
            rel = os.path.relpath(path, ROOT)
            src = top_module(rel)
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
    if not comps:
        print(f"no cycle among {len(modules)} top-level modules")
        return 0
    for comp in comps:
        print(f"cycle among {{{', '.join(comp)}}}:")
        for a in comp:
            for b in sorted(edges[a]):
                if b in comp:
                    print(f"  {a} -> {b}  ({edges[a][b]})")
    return 1


if __name__ == "__main__":
    sys.exit(main())
