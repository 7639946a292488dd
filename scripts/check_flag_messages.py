#!/usr/bin/env python3
"""Fails when a string literal of the library (src/) names a command-line flag ("--bounds").

The library names the values it refuses ("bounds 'k=1:2': ...", "steps: expected 2..2001"); the
tools in apps/ put their flags in (apps/common/tool.hpp: app::under_flag). Comments are not
checked. Allowed: a compiler's "--version" (its argument and its failure) and the generated C's comment that names
the piezo-sim option reading it. Usage: check_flag_messages.py [repo root]
"""
import pathlib
import re
import sys

repo = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
allowed = {'"--version"', "{} --version failed", "read by piezo-sim --controller-c"}
literal = re.compile(r'"(?:\\.|[^"\\])*"')
flag = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
bad = []
for f in sorted((repo / "src").rglob("*")):
    if f.suffix not in (".cpp", ".hpp", ".h") or not f.is_file():
        continue
    for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
        code = line.split("//", 1)[0] if not line.lstrip().startswith('"') else line
        for lit in literal.findall(code):
            if flag.search(lit) and not any(a in lit for a in allowed):
                bad.append(f"{f.relative_to(repo)}:{n}: {lit.strip()[:100]}: names a flag; name the value, the tool adds its flag")
for b in bad:
    print(b)
if not bad:
    print("no library message names a flag")
sys.exit(1 if bad else 0)
