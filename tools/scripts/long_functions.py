#!/usr/bin/env python3
"""Lists the functions of .cc files whose body is longer than a limit.

Usage: tools/scripts/long_functions.py [--limit N] [--all] [PATH ...]

PATH is a file or a folder (searched for *.cc); default: core adapters stream
tools. A function is a top-level brace block (at namespace level) whose
opening line ends a declarator `...) {` (or `) const {`, `) override {`, an
initialiser list, ...); its length is the number of lines from the line of
its name to its closing brace. Classes, structs, enums, namespaces,
`extern "C"` blocks and brace initialisers (data tables: `= {`) are not
functions: their member functions are counted one by one. Lambdas and local
classes count toward the function that holds them.

A function that is a data table (its body a list of entries, such as the
rigs of adapters/joint_map.cc) is exempt when the comment line just above it
says `data table (long_functions.py)`.

Prints `LENGTH NAME FILE:LINE` for each function over the limit, longest
first, and exits 1 when there is one (0 otherwise). --all prints every
function. Strings, character literals and comments are skipped, so braces in
them do not count. A checker of layout, not a C++ parser: it expects
clang-format's Google style (a function's opening brace on the line of its
closing parenthesis).
"""

import argparse
import os
import re
import sys

DEFAULT_ROOTS = ["core", "adapters", "stream", "tools"]
NOT_FUNCTION = re.compile(
    r"^\s*(template\s*<.*>\s*)?(class|struct|union|enum|namespace)\b|"
    r"extern\s+\"C\"")
NAME = re.compile(r"([A-Za-z_~][\w:~<>,]*(?:operator\s*\S+)?)\s*\(")


def strip(text):
    """Blanks out comments, strings and character literals, keeping lines."""
    out = []
    i, n = 0, len(text)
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
        elif text.startswith('R"', i) and (i == 0 or not text[i - 1].isalnum()):
            m = re.match(r'R"([^(\s]*)\(', text[i:])
            end = ")" + m.group(1) + '"' if m else '"'
            j = text.find(end, i + 2)
            j = n if j < 0 else j + len(end)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c in "\"'":
            if c == "'" and i > 0 and text[i - 1].isalnum():  # 1'000 digit separator
                out.append(" ")
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    """Yields (name, first line, length) of each function in a .cc file."""
    with open(path, encoding="utf-8", errors="replace") as f:
        raw = f.read()
    raw_lines = raw.split("\n")
    text = strip(raw)
    scopes = 0  # open namespace/class/initialiser blocks
    depth = 0  # brace depth inside the current function; 0 outside
    name, first = "", 0
    head, head_line = "", 0  # the text since the last ; { or } outside
    for number, line in enumerate(text.split("\n"), 1):
        if line.lstrip().startswith("#"):  # preprocessor line
            continue
        for c in line:
            if depth:
                depth += (c == "{") - (c == "}")
                if depth == 0 and not _is_table(raw_lines, first):
                    yield name, first, number - first + 1
                continue
            if c == "{":
                before = head.strip()
                if "(" in before and not NOT_FUNCTION.search(before) and \
                        not re.search(r"=\s*$", before):
                    m = NAME.search(before)
                    name = m.group(1) if m else "?"
                    first, depth = head_line, 1
                else:
                    scopes += 1
                head, head_line = "", 0
            elif c in ";}":
                head, head_line = "", 0
            else:
                if not head_line and not c.isspace():
                    head_line = number
                head += c
        head += "\n"


def _is_table(raw_lines, first):
    """Whether the comment line above line `first` marks a data table."""
    above = raw_lines[first - 2] if first >= 2 else ""
    return "data table (long_functions.py)" in above


def cc_files(paths):
    for p in paths:
        if os.path.isfile(p):
            yield p
            continue
        for root, _, names in os.walk(p):
            for n in sorted(names):
                if n.endswith(".cc"):
                    yield os.path.join(root, n)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--limit", type=int, default=100)
    ap.add_argument("--all", action="store_true")
    ap.add_argument("paths", nargs="*", default=DEFAULT_ROOTS)
    args = ap.parse_args()
    rows = []
    for path in cc_files(args.paths):
        for name, line, length in functions(path):
            if args.all or length > args.limit:
                rows.append((length, name, "%s:%d" % (path, line)))
    rows.sort(key=lambda r: (-r[0], r[2]))
    for length, name, where in rows:
        print("%4d %s %s" % (length, name, where))
    over = [r for r in rows if r[0] > args.limit]
    if not args.all:
        print("%d function(s) over %d lines" % (len(over), args.limit),
              file=sys.stderr)
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
