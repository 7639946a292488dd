#!/usr/bin/env python3
"""Fails when a folder of the library includes a folder of a higher layer, or folders include
each other in a cycle.

The layers are the rows of the table under "## Modules and their layers" in
docs/architecture.md, bottom first; each row's modules are the backticked names of its second
column (`apps/...` entries are the front ends above every folder of src/). A file in src/a may
include "b/..." only when b's layer is a's or one below it; every breach is printed as
`src/a/file.cpp:LINE: ...` and fails the check. Within one layer the folders may include each
other, but never in a cycle (Tarjan's strongly connected components). A folder of src/ that no
row names fails too, so that the table cannot fall behind the code.

Usage: check_includes.py [repo root]   (reads ROOT/src and ROOT/docs/architecture.md)
"""
import pathlib
import re
import sys

repo = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
root = repo / "src"
doc = repo / "docs" / "architecture.md"


def read_layers(path):
    """[(layer name, [modules])] in table order (bottom first), from the architecture document."""
    rows, in_section = [], False
    for line in path.read_text().splitlines():
        if line.startswith("## "):
            in_section = line.strip() == "## Modules and their layers"
            continue
        if not in_section or not line.startswith("|"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 2 or cells[0] in ("layer", "") or set(cells[0]) <= set("-: "):
            continue
        modules = [m for m in re.findall(r"`([^`]+)`", cells[1]) if "/" not in m]
        rows.append((cells[0], modules))
    return rows


try:
    layers = read_layers(doc)
except OSError as e:
    print(f"{doc}: cannot read the layer table: {e}")
    sys.exit(1)
if not layers:
    print(f"{doc}: no layer table under '## Modules and their layers'")
    sys.exit(1)
rank = {}
for i, (name, modules) in enumerate(layers):
    for m in modules:
        rank[m] = (i, name)

inc = re.compile(r'^\s*#\s*include\s+"([^/"]+)/[^"]+"')
graph, breaches, unlisted = {}, [], set()
for f in sorted(root.rglob("*")):
    if f.suffix not in (".hpp", ".cpp", ".h", ".in") or not f.is_file():
        continue
    folder = f.relative_to(root).parts[0]
    if len(f.relative_to(root).parts) < 2:
        continue  # files directly in src/ (none hold code)
    if folder not in rank:
        unlisted.add(folder)
    for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
        m = inc.match(line)
        if not m:
            continue
        dep = m.group(1)
        if dep == folder or not (root / dep).is_dir():
            continue
        graph.setdefault(folder, set()).add(dep)
        if dep not in rank:
            unlisted.add(dep)
        elif folder in rank and rank[dep][0] > rank[folder][0]:
            breaches.append(f"{f.relative_to(repo)}:{n}: {folder} (layer {rank[folder][0] + 1}, {rank[folder][1]}) "
                            f"includes {line.strip()[len('#include '):].strip()} of {dep} "
                            f"(layer {rank[dep][0] + 1}, {rank[dep][1]}): a folder includes only its own layer or below")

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
for b in breaches:
    print(b)
for c in cycles:
    edges = [f"{a} -> {b}" for a in c for b in sorted(graph.get(a, ())) if b in c]
    print("include cycle between folders: " + ", ".join(c) + " (" + "; ".join(edges) + ")")
for u in sorted(unlisted):
    print(f"src/{u}: the folder is in no layer of {doc.relative_to(repo)} (add it to the table)")
if breaches or cycles or unlisted:
    sys.exit(1)
print("layers respected, no include cycle: " + " < ".join("{" + ", ".join(m) + "}" for _, m in layers if m))
print("folder graph: " + ", ".join(f"{k} -> {{{', '.join(sorted(v))}}}" for k, v in sorted(graph.items())))
