#!/usr/bin/env python3
"""Lists the functions of the product code (common/, services/) longer than a
limit (default 150 lines), longest first; exit status 1 if there is one.

    scripts/check-function-length.py [--limit N] [--top K] [DIR...]

A function is a definition that starts at the beginning of a line (the
project's style: namespaces are not indented; member functions defined in a
class body are found at their indentation too) and runs to its matching
closing brace; lambdas count toward the function that holds them. Comments
and string literals are skipped when matching braces. CTest runs it
(tests/CMakeLists.txt, ProductCode.NoFunctionOver150Lines).
"""
import argparse
import os
import re
import sys

SIG = re.compile(r"^(\s*)(?!(?:if|for|while|switch|catch|return|else|do|namespace|class|struct|enum|union)\b)"
                 r"[A-Za-z_~][\w:<>,\s\*&~\[\]]*\([^;]*$")


def strip(code):
    """Code without comments, string and character literals (same length)."""
    out, i, n = [], 0, len(code)
    while i < n:
        c = code[i]
        if code.startswith("//", i):
            j = code.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif code.startswith("/*", i):
            j = code.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", code[i:j]))
            i = j
        elif code.startswith('R"', i):
            m = re.match(r'R"([^(]*)\(', code[i:])
            end = code.find(")" + m.group(1) + '"', i) if m else -1
            j = n if end < 0 else end + len(m.group(1)) + 2
            out.append(re.sub(r"[^\n]", " ", code[i:j]))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and code[j] != c:
                j += 2 if code[j] == "\\" else 1
            out.append(" " * (j + 1 - i))
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        lines = strip(f.read()).split("\n")
    i = 0
    while i < len(lines):
        m = SIG.match(lines[i])
        if not m or lines[i].rstrip().endswith(";"):
            i += 1
            continue
        # The body's opening brace within the next few lines (a signature may wrap).
        start, j, depth, opened = i, i, 0, False
        while j < len(lines) and j < i + 12:
            seg = lines[j]
            if not opened and ";" in seg and "{" not in seg:
                break
            if "{" in seg:
                opened = True
                break
            j += 1
        if not opened:
            i += 1
            continue
        k = j
        while k < len(lines):
            for ch in lines[k]:
                if ch == "{":
                    depth += 1
                elif ch == "}":
                    depth -= 1
            if depth <= 0:
                break
            k += 1
        name = re.sub(r"\s+", " ", lines[start].strip())[:90]
        yield start + 1, k - start + 1, name
        i = k + 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--limit", type=int, default=150)
    ap.add_argument("--top", type=int, default=0, help="also print the K longest")
    ap.add_argument("dirs", nargs="*", default=["common", "services"])
    a = ap.parse_args()
    found = []
    for d in a.dirs:
        for root, dirs, files in os.walk(d):
            dirs[:] = [x for x in dirs if x not in ("node_modules", "web")]
            for fn in files:
                if fn.endswith((".cpp", ".hpp", ".h", ".cc")):
                    p = os.path.join(root, fn)
                    for line, length, name in functions(p):
                        found.append((length, p, line, name))
    found.sort(reverse=True)
    over = [f for f in found if f[0] > a.limit]
    for length, p, line, name in (found[: a.top] if a.top else over):
        print(f"{length:5d} lines  {p}:{line}  {name}")
    if over:
        print(f"check-function-length: {len(over)} function(s) over {a.limit} lines", file=sys.stderr)
        return 1
    print(f"check-function-length: no function over {a.limit} lines in {', '.join(a.dirs)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
