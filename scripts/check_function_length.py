#!/usr/bin/env python3
"""Fails when a function in src/ is longer than 150 lines or one in apps/ longer than 80.

A heuristic reading of the C++ sources (no compiler): comments, string and character literals
are blanked, then braces are matched. A `{` at namespace or class scope whose header (the text
since the last `;`, `{` or `}`) holds a parameter list opens a function body; its length runs from
the line of the function's name to the line of its closing brace. Bodies inside a function
(lambdas, blocks) count as part of that function. Prints file:line: function (N lines, limit L)
for each breach. Usage: check_function_length.py [repo root] [--list]
(--list prints every function over 60 lines, longest first, and never fails; --self-test checks
the checker on made-up sources: a 151-line function in src/ and an 81-line one in apps/ fail,
150 and 80 lines pass, braces in strings, comments and lambdas do not count).
"""
import pathlib
import re
import sys

LIMITS = {"src": 150, "apps": 80}
# Known long functions, to be split (path relative to the root, function name).
EXCEPTIONS = set()

KEYWORDS = {"if", "for", "while", "switch", "catch", "return", "sizeof", "decltype", "alignof", "noexcept",
            "static_assert", "requires", "throw", "new", "delete"}
SCOPE = re.compile(r"\b(namespace|class|struct|union|enum)\b")
NAME = re.compile(r"((?:[A-Za-z_~][\w]*\s*::\s*)*(?:operator\s*[^\s(]+|~?[A-Za-z_]\w*))\s*(?:<[^()]*>)?\s*$")


def blank(text):
    """Comments, string and character literals replaced by spaces (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "R" and text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            m = re.match(r'R"([^(]*)\(', text[i:])
            if not m:
                out.append(c)
                i += 1
                continue
            end = text.find(")" + m.group(1) + '"', i)
            j = n if end < 0 else end + len(m.group(1)) + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c in "\"'":
            if c == "'" and i > 0 and text[i - 1].isalnum():  # a digit separator (1'000)
                out.append(" ")
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(" " * (j - i))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def function_name(header):
    """The name of the function a header declares, or None when it declares none."""
    h = re.sub(r"^\s*#.*$", "", header, flags=re.M).strip()
    if not h or "(" not in h or h.endswith("=") or re.search(r"=\s*\[", h):
        return None
    if re.search(r"\[[^\]]*\]\s*(\([^)]*\))?\s*(mutable\s*)?(->[^{]*)?$", h):
        return None  # a lambda
    depth, first = 0, -1
    for k, ch in enumerate(h):  # the first '(' at template depth 0
        if ch == "<":
            depth += 1
        elif ch == ">":
            depth = max(0, depth - 1)
        elif ch == "(" and depth == 0:
            first = k
            break
    if first < 0:
        return None
    m = NAME.search(h[:first])
    if not m:
        return None
    name = re.sub(r"\s+", "", m.group(1))
    if name.split("::")[-1] in KEYWORDS:
        return None
    return name


def functions(text):
    """(name, first line, last line) of every function body at namespace or class scope."""
    src = blank(text)
    line_of = []
    line = 1
    for ch in src:
        line_of.append(line)
        if ch == "\n":
            line += 1
    stack = []  # 'scope' | 'function' | 'block'
    header_start = 0
    found = []
    i, n = 0, len(src)
    while i < n:
        ch = src[i]
        if ch in ";}":
            if ch == "}" and stack:
                kind, name, first = stack.pop()
                if kind == "function":
                    found.append((name, first, line_of[i]))
            header_start = i + 1
        elif ch == "{":
            if any(k == "function" for k, _, _ in stack):
                stack.append(("block", None, 0))
                header_start = i + 1
                i += 1
                continue
            header = src[header_start:i]
            # A braced member initialiser of a constructor (": a_{x}, b_{y} {"): part of the header.
            if re.search(r"\)\s*(noexcept\s*)?:", header) and re.search(r"[\w>]\s*$", header):
                depth, j = 0, i
                while j < n:
                    depth += src[j] == "{"
                    depth -= src[j] == "}"
                    if depth == 0:
                        break
                    j += 1
                i = j + 1
                continue
            name = function_name(header)
            if name and not SCOPE.search(header.split("(")[0]):
                first = line_of[header_start + len(header) - len(header.lstrip())]
                m = re.search(re.escape(name.split("::")[-1]) + r"\s*(<[^()]*>)?\s*\(", header)
                if m:
                    first = line_of[header_start + m.start()]
                stack.append(("function", name, first))
            elif SCOPE.search(header) or re.search(r'extern\s*$', header):
                stack.append(("scope", None, 0))
            else:
                stack.append(("block", None, 0))
            header_start = i + 1
        i += 1
    return found


def self_test():
    import tempfile

    def body(lines):
        return "\n".join(f"  x += {i};  // {{" for i in range(lines - 2))

    cases = [
        ("src/a/long.cpp", 151, 1), ("src/a/ok.cpp", 150, 0), ("apps/b/long.cpp", 81, 1), ("apps/b/ok.cpp", 80, 0),
    ]
    failures = 0
    for path, lines, want in cases:
        with tempfile.TemporaryDirectory() as d:
            f = pathlib.Path(d) / path
            f.parent.mkdir(parents=True)
            (pathlib.Path(d) / ("apps" if path.startswith("src") else "src")).mkdir()
            # The signature line, lines - 2 body lines (one of them a lambda) and the closing brace.
            text = ('namespace n {\nconst char* s = "}";\nint f(int x) {\n  auto g = [](int y) { return y; };\n'
                    + body(lines - 1) + "\n}\n}  // namespace n\n")
            f.write_text(text)
            found = functions(f.read_text())
            length = found[0][2] - found[0][1] + 1 if found else 0
            got = 1 if length > LIMITS[path.split("/")[0]] else 0
            if got != want or found[0][0] != "f":
                print(f"self-test: {path}: {lines} lines read as {found}, expected {'a breach' if want else 'within the limit'}")
                failures += 1
    if not failures:
        print("self-test: 151 / 81 lines fail, 150 / 80 pass")
    return 1 if failures else 0


def main():
    if "--self-test" in sys.argv:
        return self_test()
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    listing = "--list" in sys.argv
    root = pathlib.Path(args[0] if args else ".").resolve()
    breaches, rows = [], []
    for top, limit in LIMITS.items():
        for f in sorted((root / top).rglob("*")):
            if f.suffix not in (".cpp", ".hpp", ".h"):
                continue
            rel = f.relative_to(root).as_posix()
            for name, first, last in functions(f.read_text(errors="replace")):
                length = last - first + 1
                rows.append((length, rel, first, name, limit))
                short = name.split("::")[-1]
                if length > limit and (rel, short) not in EXCEPTIONS:
                    breaches.append(f"{rel}:{first}: {name} ({length} lines, limit {limit})")
    if listing:
        for length, rel, first, name, limit in sorted(rows, reverse=True):
            if length > 60:
                print(f"{length:5d} {rel}:{first}: {name} (limit {limit})")
        return 0
    for b in breaches:
        print("function too long: " + b)
    known = [f"{r}:{n}" for r, n in sorted(EXCEPTIONS)]
    if not breaches:
        print(f"every function within its limit ({', '.join(f'{k}/: {v} lines' for k, v in LIMITS.items())}); "
              f"known exceptions: {', '.join(known) if known else 'none'}")
    return 1 if breaches else 0


if __name__ == "__main__":
    sys.exit(main())
