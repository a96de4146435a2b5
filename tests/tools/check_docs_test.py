#!/usr/bin/env python3
"""tests/tools/check_docs_test.py: tools/scripts/check_docs.py on tiny trees.

Each case writes a small repository (README.md, docs/*.md, a few code
files) into a temporary folder, runs the checker on it with --root and
compares its exit status and the FILE:LINE lines it printed with the ones
written here by hand: a clean tree passes; a link to a missing file, a link
to a missing section, a code path that does not exist, a bare file name
that no file has and a docs file the README's index leaves out are each
reported at their line; the archive's code paths are not checked, its links
are. Exit 0 on success, 1 on failure.
"""
import os
import subprocess
import sys
import tempfile
import unittest

CHECKER = os.path.normpath(
    os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                 "tools", "scripts", "check_docs.py"))

CODE = {
    "core/search.h": "// search\n",
    "tools/cli/flags.cc": "// flags\n",
    "tests/core/search_test.cc": "// test\n",
}

CLEAN_README = """\
# Project

See [the design](docs/design.md), its [hub rule](docs/design.md#hubs-coresearchh)
and [the second one](docs/design.md#start-1), and [below](#the-map).
Start with `core/search.h` (`core/search.h:12-20`); flags are in
tools/cli/flags.cc and `flags.cc`; tests in `tests/core/`, e.g.
`tests/core/*_test.cc`. Placeholders are not paths: `tests/...`,
`core/<name>.h`. Build output: `build/bin/kinematch`; beside the checkout:
`../shared/data`.

## The map

## Docs

[design](docs/design.md)

```sh
tools/cli/flags.cc --help   # a code block's paths are checked too
```

In code a link is not a link: `[x](nowhere.md)`. A [reference][r] and
<img src="docs/design.md"> resolve too, and so does [an escaped
name](docs/design%2Emd).

[r]: docs/design.md#start
"""

CLEAN_DESIGN = """\
# Design

Back to the [README](../README.md#project).

## Hubs (`core/search.h`)

## Start

## Start

## Clips and *recordings*: ε-recall — 2×
"""


def write_tree(root, files):
    for rel, text in files.items():
        path = os.path.join(root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)


def run_checker(files):
    """Runs the checker on CODE + files; without a README.md in files, a
    README whose docs index links every docs/*.md of files."""
    if "README.md" not in files:
        docs = sorted(f for f in files if f.startswith("docs/"))
        index = "".join("[%s](%s)\n" % (d, d) for d in docs)
        files = dict(files, **{"README.md": "# Project\n\n## Docs\n\n" + index})
    with tempfile.TemporaryDirectory() as root:
        write_tree(root, dict(CODE, **files))
        proc = subprocess.run([sys.executable, CHECKER, "--root", root],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              universal_newlines=True, timeout=60)
        return proc.returncode, proc.stdout.splitlines(), proc.stderr


class CheckDocsTest(unittest.TestCase):

    def test_clean_tree_passes(self):
        status, lines, err = run_checker({"README.md": CLEAN_README,
                                          "docs/design.md": CLEAN_DESIGN})
        self.assertEqual(lines, [], err)
        self.assertEqual(status, 0, err)
        self.assertIn(": ok", err)

    def test_slugs_follow_github(self):
        # The last heading: emphasis and backticks dropped, punctuation (the
        # colon, the dash, the times sign) dropped, letters like ε kept.
        design = CLEAN_DESIGN + "\n[c](#clips-and-recordings-ε-recall--2)\n"
        status, lines, err = run_checker({"docs/design.md": design})
        self.assertEqual((status, lines), (0, []), err)

    def test_each_problem_is_reported_at_its_line(self):
        readme = "\n".join([
            "# Project",
            "A [missing file](docs/gone.md).",                  # line 2
            "A [missing section](docs/design.md#no-such).",    # line 3
            "The old `tools/cmd_bench.cc` and `core/gone.h:10`.",  # line 4
            "Prose names core/also_gone.cc too.",              # line 5
            "A bare `bench_retrieval.cc`.",                    # line 6
            "An [image](docs/figures/none.svg) and [here](#nope).",  # line 7
            '<img src="docs/none.png"> and',                  # line 8
            "[ref]: docs/design.md#gone",                      # line 9
            "A [link whose text runs",                         # line 10
            "over two lines](docs/design.md#also-gone).",      # line 11
            "",
        ])
        status, lines, err = run_checker({"README.md": readme,
                                          "docs/design.md": CLEAN_DESIGN})
        self.assertEqual(status, 1, err)
        self.assertEqual(lines, [
            "README.md:2: link to docs/gone.md: no such file (docs/gone.md)",
            "README.md:3: link to docs/design.md#no-such: docs/design.md has "
            "no section #no-such",
            "README.md:4: names tools/cmd_bench.cc, which does not exist",
            "README.md:4: names core/gone.h, which does not exist",
            "README.md:5: names core/also_gone.cc, which does not exist",
            "README.md:6: names bench_retrieval.cc, which no file in the "
            "repository is called",
            "README.md:7: link to docs/figures/none.svg: no such file "
            "(docs/figures/none.svg)",
            "README.md:7: link to #nope: README.md has no section #nope",
            "README.md:8: link to docs/none.png: no such file "
            "(docs/none.png)",
            "README.md:9: link to docs/design.md#gone: docs/design.md has no "
            "section #gone",
            "README.md:11: link to docs/design.md#also-gone: docs/design.md "
            "has no section #also-gone",
        ])
        self.assertIn("11 problems", err)

    def test_docs_index_lists_every_docs_file(self):
        readme = "# Project\n\n## Docs\n\n[design](docs/design.md)\n"
        status, lines, err = run_checker({"README.md": readme,
                                          "docs/design.md": CLEAN_DESIGN,
                                          "docs/wire.md": "# Wire\n"})
        self.assertEqual(status, 1, err)
        self.assertEqual(lines, [
            "README.md:3: the docs index does not link docs/wire.md"])

    def test_links_resolve_from_the_linking_file(self):
        # docs/a.md links design.md (docs/design.md) and ../core/search.h;
        # "docs/design.md" from inside docs/ would be docs/docs/design.md.
        docs_a = ("# A\n[d](design.md#start) [s](../core/search.h) "
                  "[bad](docs/design.md)\n")
        status, lines, err = run_checker({"docs/design.md": CLEAN_DESIGN,
                                          "docs/a.md": docs_a})
        self.assertEqual(status, 1, err)
        self.assertEqual(lines, [
            "docs/a.md:2: link to docs/design.md: no such file "
            "(docs/docs/design.md)"])

    def test_archive_paths_are_history_but_links_are_checked(self):
        archive = ("# Archive\nRun with `tools/cmd_bench.cc` (as it was).\n"
                   "See [the design](design.md#gone).\n")
        status, lines, err = run_checker({"docs/design.md": CLEAN_DESIGN,
                                          "docs/results-archive.md": archive})
        self.assertEqual(status, 1, err)
        self.assertEqual(lines, [
            "docs/results-archive.md:3: link to design.md#gone: "
            "docs/design.md has no section #gone"])


if __name__ == "__main__":
    result = unittest.main(exit=False).result
    sys.exit(0 if result.wasSuccessful() else 1)
