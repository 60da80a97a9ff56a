#!/usr/bin/env python3
"""Lists C++ functions longer than a limit, longest first.

usage: scripts/long_functions.py [--max N] [--include-tests] [DIR ...]
DIR defaults to the repository's engine mapstore server clients. A function's length is its body's lines, from
the line of its opening brace to the line of its closing one (lambdas and local classes count
toward the function that holds them). Tests (tests/, *_test.cc) are left out unless
--include-tests. Exit 1 when a function is over --max (default 120), so CI can hold the line.
"""
import os
import re
import sys

CONTROL = re.compile(r"\b(if|for|while|switch|catch|do|else|try)\s*(\(|$)")
SCOPE = re.compile(r"\b(namespace|class|struct|union|enum)\b[^()]*$|extern\s+\"C\"\s*$")


def strip(text):
    """The source with comments, strings and character literals blanked (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("\n" * text.count("\n", i, j))
            i = j
        elif text.startswith('R"', i):
            m = re.match(r'R"([^(]*)\(', text[i:])
            end = text.find(")" + (m.group(1) if m else "") + '"', i)
            j = n if end < 0 else end + len(m.group(1) if m else "") + 2
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + c)
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    """(name, first line, last line) of each outermost function body in the file."""
    src = strip(open(path, errors="replace").read())
    stack, found, head_start, line = [], [], 0, 1
    for i, c in enumerate(src):
        if c == "\n":
            line += 1
        elif c in ";{}":
            head = " ".join(src[head_start:i].split())
            if c == "{":
                in_function = any(kind == "fn" for kind, _, _ in stack)
                kind = "other"
                if not in_function:
                    if SCOPE.search(head):
                        kind = "scope"
                    elif ")" in head and not CONTROL.search(head) and not head.endswith("="):
                        kind = "fn"
                name = re.sub(r"\(.*", "", head).split()[-1] if kind == "fn" and "(" in head else ""
                stack.append((kind, name, line))
            elif c == "}" and stack:
                kind, name, start = stack.pop()
                if kind == "fn":
                    found.append((name, start, line))
            head_start = i + 1
    return found


def main(argv):
    limit, tests, dirs = 120, False, []
    it = iter(argv)
    for a in it:
        if a == "--max":
            limit = int(next(it))
        elif a == "--include-tests":
            tests = True
        else:
            dirs.append(a)
    rows = []
    root_dir = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    default = [os.path.relpath(os.path.join(root_dir, d)) for d in ("engine", "mapstore", "server", "clients")]
    for d in dirs or default:
        for root, _, files in os.walk(d):
            if not tests and (os.sep + "tests" in os.sep + root):
                continue
            for f in files:
                if f.endswith((".cc", ".h")) and (tests or not f.endswith("_test.cc")):
                    p = os.path.join(root, f)
                    rows += [(end - start + 1, name, p, start) for name, start, end in functions(p)]
    long = sorted((r for r in rows if r[0] > limit), reverse=True)
    for n, name, p, start in long:
        print("%5d  %s  %s:%d" % (n, name, p, start))
    print("%d functions over %d lines" % (len(long), limit))
    return 1 if long else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
