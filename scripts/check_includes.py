#!/usr/bin/env python3
"""Fails when the library's folders include each other in a cycle.

Reads every `#include "<folder>/<file>"` under src/, builds the folder graph (an edge a -> b when
a file in src/a includes one in src/b) and prints each cycle. Usage: check_includes.py [repo root]
"""
import pathlib
import re
import sys

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".") / "src"
inc = re.compile(r'^\s*#\s*include\s+"([^/"]+)/[^"]+"', re.M)
graph = {}
for f in root.rglob("*"):
    if f.suffix not in (".hpp", ".cpp", ".h"):
        continue
    folder = f.relative_to(root).parts[0]
    for dep in inc.findall(f.read_text(errors="replace")):
        if dep != folder and (root / dep).is_dir():
            graph.setdefault(folder, set()).add(dep)

# Tarjan's strongly connected components: any component with more than one folder is a cycle.
index, low, stack, on, comps = {}, {}, [], set(), []
def visit(v, counter=[0]):
    index[v] = low[v] = counter[0]
    counter[0] += 1
    stack.append(v)
    on.add(v)
    for w in sorted(graph.get(v, ())):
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
        comps.append(sorted(comp))

for v in sorted(graph):
    if v not in index:
        visit(v)
cycles = [c for c in comps if len(c) > 1]
for c in cycles:
    edges = [f"{a} -> {b}" for a in c for b in sorted(graph.get(a, ())) if b in c]
    print("include cycle between folders: " + ", ".join(c) + " (" + "; ".join(edges) + ")")
if not cycles:
    order = ", ".join(f"{k} -> {{{', '.join(sorted(v))}}}" for k, v in sorted(graph.items()))
    print("no include cycle between folders: " + order)
sys.exit(1 if cycles else 0)
