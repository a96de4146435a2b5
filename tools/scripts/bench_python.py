#!/usr/bin/env python3
"""Python Index.query against the in-process C++ search, same queries, one run.

    PYTHONPATH=build/python /usr/bin/python3 tools/scripts/bench_python.py \
        [--index INDEX] [--queries 20] [--repeat 15] [--rounds 2] [--method M]

C++: build/bin/kinematch_query_bench times AnalyzeMotion + Database::Search
per query (what `kinematch query` times, and freeing its results), the
query read beforehand; it runs beside this script, answering one query at a
time, so that C++ and Python time each query back to back.
Python: Index.query(motion) on the same file, read beforehand with
load_motion, timed around the whole call (options, GIL release, hits turned
into Python objects included). Each query's time on each side is the median
of its repeats, then the median over --rounds rounds. Prints both
medians over the queries, their ratio, and the median of the per-query
ratios. It also prints, for the same calls, the Python wall time over the
C++ analysis + search time measured inside the call (QueryStats.seconds):
what the binding adds, free of the difference between two processes. The
goal (issue 23): Python <= 1.1x C++.

Without --index, the dev split (KINEMATCH_DATA/splits/dev.csv) is indexed
with the CLI into build/bench_python/dev.kmi. Queries: the first HDM05 takes
(sorted) of actors bk and dg, class by class, which dev.csv does not hold.
"""

import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--data", default=os.environ.get("KINEMATCH_DATA", os.path.join(os.path.dirname(ROOT), "shared", "data")))
    ap.add_argument("--index")
    ap.add_argument("--queries", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--method", default="two-level")
    args = ap.parse_args()
    sys.path.insert(0, os.path.join(args.build, "python"))
    import kinematch  # noqa: E402

    index_path = args.index
    if index_path is None:
        out = os.path.join(args.build, "bench_python")
        os.makedirs(out, exist_ok=True)
        index_path = os.path.join(out, "dev.kmi")
        subprocess.run(
            [os.path.join(args.build, "bin", "kinematch"), "build", "--out", index_path, "--root", args.data,
             "--quiet", os.path.join(args.data, "splits", "dev.csv")],
            check=True)
    queries = []
    for take in range(1, 10):
        for folder in range(1, 12):
            for actor in ("bk", "dg"):
                files = sorted(glob.glob(os.path.join(args.data, "hdm05", "train", str(folder), "HDM_%s_*.amc" % actor)))
                if len(files) >= take and files[take - 1] not in queries:
                    queries.append(files[take - 1])
    queries = queries[: args.queries]

    index = kinematch.Index.load(index_path)
    motions = [kinematch.load_motion(q) for q in queries]
    cpp = {q: [] for q in queries}
    py = {q: [] for q in queries}
    same_call = {q: [] for q in queries}
    bench = os.path.join(args.build, "bin", "kinematch_query_bench")
    proc = subprocess.Popen([bench, "--index", index_path, "--repeat", str(args.repeat), "--method", args.method],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    for _ in range(args.rounds):
        for q, m in zip(queries, motions):
            # C++ then Python on the same query, back to back.
            proc.stdin.write(q + "\n")
            proc.stdin.flush()
            o = json.loads(proc.stdout.readline())
            assert o["query"] == q
            cpp[q].append(o["median_s"])
            index.query(m, method=args.method)  # warm
            times, inner = [], []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                _, stats = index.query(m, method=args.method, return_stats=True)
                times.append(time.perf_counter() - t0)
                inner.append(stats.seconds)
            py[q].append(statistics.median(times))
            same_call[q].append(statistics.median([t / s for t, s in zip(times, inner)]))
    proc.stdin.close()
    if proc.wait() != 0:
        raise SystemExit("kinematch_query_bench failed")
    cpp_q = [statistics.median(cpp[q]) for q in queries]
    py_q = [statistics.median(py[q]) for q in queries]
    cpp_med, py_med = statistics.median(cpp_q), statistics.median(py_q)
    ratios = [p / c for p, c in zip(py_q, cpp_q)]
    print("index %s (%d motions), %d queries, %s, %d rounds x %d repeats" %
          (index_path, len(index), len(queries), args.method, args.rounds, args.repeat))
    print("C++ AnalyzeMotion+Search median %.3f ms; Python Index.query median %.3f ms; ratio %.3f; "
          "per-query ratio median %.3f (min %.3f, max %.3f)" %
          (cpp_med * 1e3, py_med * 1e3, py_med / cpp_med, statistics.median(ratios), min(ratios), max(ratios)))
    same = [statistics.median(same_call[q]) for q in queries]
    print("same call: Python wall time / the C++ analysis+search time measured inside it (QueryStats.seconds): "
          "median %.3f (max %.3f)" % (statistics.median(same), max(same)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
