"""Tests of the kinematch Python module (python/kinematch_module.cc).

The expected answers come from elsewhere than the module: hits and index
bytes from the CLI (`kinematch build`, `kinematch query --json`), wire
messages from the library's C++ codec (kinematch_wire_sample) and from
`kinematch serve` (over pyzmq, skipped without it), positions from
the files as the numbers they hold. Run by tools/test.sh as
`python3 -m pytest -q tests/python` with PYTHONPATH=build/python;
KINEMATCH_BUILD names another build folder, KINEMATCH_DATA the data.
A missing module is an import error (a failure), not a skip.
"""

import glob
import json
import math
import os
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import kinematch

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BUILD = os.environ.get("KINEMATCH_BUILD", os.path.join(ROOT, "build"))
CLI = os.path.join(BUILD, "bin", "kinematch")
WIRE_SAMPLE = os.path.join(BUILD, "bin", "kinematch_wire_sample")
DATA = os.environ.get("KINEMATCH_DATA", os.path.join(os.path.dirname(ROOT), "shared", "data"))
DEV = os.path.join(DATA, "splits", "dev.csv")

needs_data = pytest.mark.skipif(not os.path.exists(DEV), reason="no data at " + DATA)


def run_cli(*args):
    r = subprocess.run([CLI, *args], capture_output=True, text=True)
    assert r.returncode == 0, "kinematch %s failed: %s" % (" ".join(args), r.stderr)
    return r.stdout


def cli_hits(index, query, *flags):
    out = run_cli("query", "--index", index, "--json", "--quiet", *flags, query)
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def g6(v):
    """A float as the CLI's JSON writes it (JsonNumber: %.6g)."""
    return float("%.6g" % v)


def fixed4(v):
    """JsonFixed(v, 4): rounded half away from zero to 4 decimals."""
    return math.floor(v * 1e4 + 0.5) / 1e4


def assert_same_hits(py_hits, cli):
    assert len(py_hits) == len(cli) > 0
    for h, c in zip(py_hits, cli):
        assert h.rank == c["rank"]
        assert (h.motion, h.start, h.end, h.label) == (c["motion"], c["start"], c["end"], c["label"])
        assert g6(h.distance) == c["distance"]
        assert g6(h.score) == c["score"]
        if c["confidence"] is None:
            assert h.confidence is None
        else:
            assert fixed4(h.confidence) == c["confidence"]


def hdm05_queries():
    """Real HDM05 takes of actors that the dev index does not hold (bk, dg),
    one per class folder, and two files the index holds (self-matches)."""
    out = []
    for folder in range(1, 12):
        actor = "dg" if folder % 2 else "bk"
        files = sorted(glob.glob(os.path.join(DATA, "hdm05", "train", str(folder), "HDM_%s_*.amc" % actor)))
        if files:
            out.append(files[0])
    out.append(os.path.join(DATA, "cmu-iclone/All_BVH/subjects/002/002_01.bvh"))
    out.append(
        os.path.join(
            DATA,
            "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_kick_normal_001.bvh",
        )
    )
    return out


@pytest.fixture(scope="session")
def indexes(tmp_path_factory):
    """The dev split indexed by the CLI and by Index.build, same options."""
    if not os.path.exists(DEV):
        pytest.skip("no data at " + DATA)
    d = tmp_path_factory.mktemp("idx")
    cli_path = str(d / "cli.kmi")
    py_path = str(d / "py.kmi")
    run_cli("build", "--out", cli_path, "--root", DATA, "--threads", "2", "--quiet", DEV)
    index = kinematch.Index.build(DEV, out=py_path, root=DATA, threads=2)
    return cli_path, py_path, index


# ---------------------------------------------------------------------------
# load_motion


@needs_data
def test_load_motion_bvh_matches_the_file():
    # The first frame of a Bandai BVH: the root (Hips) position channels,
    # in cm in the file, are its global position in metres.
    path = os.path.join(
        DATA, "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_walk_normal_001.bvh"
    )
    with open(path) as f:
        text = f.read()
    motion_part = text.split("MOTION")[1].split("\n")
    frames_line = [l for l in motion_part if l.startswith("Frames:")][0]
    time_line = [l for l in motion_part if l.startswith("Frame Time:")][0]
    first = [l for l in motion_part if l.strip() and not l.startswith(("Frames:", "Frame Time:"))][0]
    root_xyz = np.array([float(v) for v in first.split()[:3]]) / 100.0
    m = kinematch.load_motion(path)
    assert m.frames.shape == (int(frames_line.split()[1]), m.num_joints, 3)
    assert m.frames.dtype == np.float32
    assert m.fps == pytest.approx(1.0 / float(time_line.split(":")[1]))
    root_name = text.split("ROOT")[1].split()[0]
    assert m.joints[0] == root_name and m.parents[0] == -1
    assert all(p < j for j, p in enumerate(m.parents))
    assert np.allclose(m.frames[0, 0], root_xyz, atol=1e-5)
    assert not m.frames.flags.writeable


@needs_data
def test_load_motion_amc_rate_and_body():
    path = os.path.join(DATA, "hdm05/train/10/HDM_bd_squat1Reps_001_120.amc")
    m = kinematch.load_motion(path, amc_fps=60)
    assert m.fps == 60 and m.num_joints == 31 and m.joints[0] == "root"
    with open(path, "rb") as f:
        amc_frames = sum(1 for line in f if line.strip().isdigit())
    assert m.num_frames == amc_frames
    b = m.body()
    assert b.joints == kinematch.BODY_JOINTS and b.parents == kinematch.BODY_PARENTS
    assert b.frames.shape == (m.num_frames, 19, 3)


# ---------------------------------------------------------------------------
# Index.build = kinematch build


def test_build_writes_the_cli_bytes(indexes):
    cli_path, py_path, index = indexes
    with open(cli_path, "rb") as a, open(py_path, "rb") as b:
        assert a.read() == b.read()
    assert len(index) == 30 and index.has_calibration and index.bad == []
    assert index.motions[0] == "hdm05/train/1/HDM_bd_depositFloorR_001_120.amc"
    assert index.labels[0] == "depositFloorR"


def test_build_with_options_writes_the_cli_bytes(tmp_path, indexes):
    files = [
        os.path.join(DATA, "hdm05/train/%d" % k, f)
        for k in (3, 10)
        for f in sorted(os.listdir(os.path.join(DATA, "hdm05/train/%d" % k)))[:3]
    ]
    cli_path, py_path = str(tmp_path / "c.kmi"), str(tmp_path / "p.kmi")
    run_cli("build", "--out", cli_path, "--threads", "1", "--quiet", "--feature-set", "F30", "--tau", "0.02", *files)
    idx = kinematch.build(files, py_path, threads=1, feature_set="F30", tau=0.02)
    assert idx.options["feature_set"] == "F30" and idx.options["tau"] == 0.02
    with open(cli_path, "rb") as a, open(py_path, "rb") as b:
        assert a.read() == b.read()


# ---------------------------------------------------------------------------
# Index.query = kinematch query --json


@needs_data
@pytest.mark.parametrize("method", ["two-level", "exhaustive"])
@pytest.mark.parametrize("match", ["auto", "clip", "window"])
def test_query_equals_cli(indexes, method, match):
    cli_path, _, _ = indexes
    index = kinematch.Index.load(cli_path)
    for q in hdm05_queries():
        expected = cli_hits(cli_path, q, "--method", method, "--match", match)
        assert_same_hits(index.query(q, method=method, match=match), expected)


@needs_data
def test_query_options_equal_cli(indexes):
    cli_path, _, _ = indexes
    index = kinematch.Index(cli_path)
    q = hdm05_queries()[2]
    assert_same_hits(index.query(q, top=3), cli_hits(cli_path, q, "--top", "3"))
    assert_same_hits(
        index.query(q, min_confidence=0.3, max_leaves=4, hub_weight=0.0),
        cli_hits(cli_path, q, "--min-confidence", "0.3", "--max-leaves", "4", "--hub-weight", "0"),
    )
    assert_same_hits(index.query(q, range=(10, 90)), cli_hits(cli_path, q, "--range", "10:90"))


@needs_data
def test_query_by_motion_and_array_equal_cli(indexes):
    cli_path, _, _ = indexes
    index = kinematch.Index.load(cli_path)
    for q in hdm05_queries()[:3] + hdm05_queries()[-1:]:
        expected = cli_hits(cli_path, q)
        m = kinematch.load_motion(q)
        assert_same_hits(index.query(m), expected)
        frames = np.array(m.frames, dtype=np.float64)  # any float dtype
        assert_same_hits(index.query(frames, fps=m.fps, joints=m.joints, parents=m.parents), expected)
        b = m.body()
        assert_same_hits(index.query(np.array(b.frames), fps=b.fps), expected)


def test_python_built_index_answers_the_cli(indexes):
    cli_path, py_path, index = indexes
    for q in hdm05_queries()[:4]:
        expected = cli_hits(cli_path, q)
        assert_same_hits(index.query(q), expected)
        assert cli_hits(py_path, q) == expected


def test_query_from_threads(indexes):
    cli_path, _, index = indexes
    queries = hdm05_queries()[:4]
    expected = {q: [(h.motion, h.start, h.end, h.distance) for h in index.query(q)] for q in queries}
    got, errors = {}, []

    def work(q):
        try:
            got[q] = [(h.motion, h.start, h.end, h.distance) for h in index.query(q)]
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(q,)) for q in queries]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and got == expected


def test_query_stats(indexes):
    _, _, index = indexes
    hits, stats = index.query(hdm05_queries()[0], return_stats=True)
    assert len(hits) == 10 and stats.candidate_motions > 0 and stats.cells > 0 and stats.seconds > 0
    d = hits[0].to_dict()
    assert list(d) == ["rank", "motion", "start", "end", "distance", "label", "confidence", "score"]


# ---------------------------------------------------------------------------
# analyze


@needs_data
def test_analyze_tiles_the_motion():
    a = kinematch.analyze(os.path.join(DATA, "hdm05/train/7/HDM_bd_lieDownFloor_001_120.amc"))
    n = a["num_frames"]
    assert a["fps"] == 30 and a["source_fps"] == 120 and a["features"].shape[0] == n
    for key in ("intervals", "segments"):
        spans = a[key]
        assert spans[0][0] == 0 and spans[-1][1] == n
        assert all(s < e for s, e in spans)
        assert all(spans[i][1] == spans[i + 1][0] for i in range(len(spans) - 1))


# ---------------------------------------------------------------------------
# wire


def test_encode_frame_round_trip():
    pos = np.arange(12, dtype=np.float32).reshape(4, 3) / 10
    skel = {"joints": ["a", "b", "c", "d"], "parents": [-1, 0, 1, 1]}
    d = kinematch.wire.decode(kinematch.wire.encode_frame("s1", 7, 120, pos, skeleton=skel, capture_time_us=5))
    assert d["type"] == "frame" and d["session"] == "s1" and d["seq"] == 7
    assert d["fps"] == 120 and d["capture_time_us"] == 5
    assert np.array_equal(d["positions"], pos)
    assert d["skeleton"] == skel
    d = kinematch.wire.decode(kinematch.wire.encode_frame("s1", 8, 120, pos.ravel()))
    assert d["skeleton"] is None and np.array_equal(d["positions"], pos)
    assert kinematch.wire.frame_topic("s1") == "frame.s1"


def test_encode_frame_decodes_in_cpp(tmp_path):
    pos = np.array([[0.5, 1.0, -0.25], [0.5, 1.5, -0.25]], dtype=np.float32)
    path = tmp_path / "f.bin"
    path.write_bytes(kinematch.wire.encode_frame("cam", 42, 60, pos, skeleton=(["hip", "head"], [-1, 0]), capture_time_us=9))
    r = subprocess.run([WIRE_SAMPLE, "decode", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == {
        "session": "cam",
        "seq": 42,
        "capture_time_us": 9,
        "fps": 60.0,
        "positions": [0.5, 1.0, -0.25, 0.5, 1.5, -0.25],
        "joints": ["hip", "head"],
        "parents": [-1, 0],
    }


def test_decode_cpp_messages(tmp_path):
    r = subprocess.run([WIRE_SAMPLE, "encode", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    expected = json.loads(r.stdout)
    ms = kinematch.wire.decode((tmp_path / "match_set.bin").read_bytes())
    want = expected["match_set"]
    assert ms["type"] == "match_set"
    for key in ("session", "seq", "capture_time_us", "window_first_seq", "window_frames", "reason"):
        assert ms[key] == want[key], key
    assert len(ms["matches"]) == len(want["matches"])
    for got, w in zip(ms["matches"], want["matches"]):
        assert (got["motion"], got["label"], got["start"], got["end"]) == (w["motion"], w["label"], w["start"], w["end"])
        assert np.float32(got["distance"]) == np.float32(w["distance"])
        assert np.float32(got["fps"]) == np.float32(w["fps"])
        if w["confidence"] < 0:
            assert got["confidence"] is None
        else:
            assert np.float32(got["confidence"]) == np.float32(w["confidence"])
    st = kinematch.wire.decode((tmp_path / "session_status.bin").read_bytes())
    assert st == dict(type="session_status", **expected["session_status"])
    fr = kinematch.wire.decode((tmp_path / "frame.bin").read_bytes())
    want = expected["frame"]
    assert fr["positions"].ravel().tolist() == want["positions"]
    assert fr["skeleton"] == {"joints": want["joints"], "parents": want["parents"]}


def envelope_with_payload_type(t):
    """A minimal valid Envelope (file identifier KMW1) whose union says
    payload type t and points to an empty table."""
    buf = struct.pack("<I4s", 16, b"KMW1")
    buf += struct.pack("<HHHH", 8, 12, 4, 8)  # vtable at 8: payload_type, payload
    buf += struct.pack("<iB3xI", 8, t, 4)  # table at 16; payload -> 28
    buf += struct.pack("<iHH", -4, 4, 4)  # empty table at 28, its vtable at 32
    return buf


def test_decode_unknown_payload():
    d = kinematch.wire.decode(envelope_with_payload_type(9))
    assert d["type"] == "unknown" and d["payload_type"] == 9


# ---------------------------------------------------------------------------
# bad input raises, naming the problem


def test_bad_wire_input_raises():
    good = kinematch.wire.encode_frame("s", 1, 30, np.zeros((2, 3), np.float32))
    with pytest.raises(ValueError, match="too short|verif"):
        kinematch.wire.decode(b"abc")
    with pytest.raises(ValueError):
        kinematch.wire.decode(good[: len(good) // 2])
    with pytest.raises(ValueError, match="identifier|KMW1|verif"):
        kinematch.wire.decode(good[:4] + b"XXXX" + good[8:])
    with pytest.raises(TypeError):
        kinematch.wire.decode("not bytes")
    with pytest.raises(ValueError, match="not finite"):
        kinematch.wire.encode_frame("s", 1, 30, np.array([[0, np.nan, 0]], np.float32))
    with pytest.raises(ValueError, match="shape"):
        kinematch.wire.encode_frame("s", 1, 30, np.zeros((2, 4), np.float32))
    with pytest.raises(ValueError, match="session"):
        kinematch.wire.encode_frame("", 1, 30, np.zeros((2, 3), np.float32))
    with pytest.raises(ValueError, match="fps"):
        kinematch.wire.encode_frame("s", 1, 0, np.zeros((2, 3), np.float32))
    with pytest.raises(TypeError, match="skeleton"):
        kinematch.wire.encode_frame("s", 1, 30, np.zeros((2, 3), np.float32), skeleton=42)
    with pytest.raises(ValueError, match="skeleton has 1 joints"):
        kinematch.wire.encode_frame("s", 1, 30, np.zeros((2, 3), np.float32), skeleton=(["a"], [-1]))


def test_bad_files_raise(tmp_path):
    with pytest.raises(FileNotFoundError):
        kinematch.load_motion(str(tmp_path / "missing.bvh"))
    with pytest.raises(FileNotFoundError):
        kinematch.Index.load(tmp_path / "missing.kmi")
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    with pytest.raises(ValueError, match="bad.bvh"):
        kinematch.load_motion(str(bad))
    other = tmp_path / "x.txt"
    other.write_text("hello")
    with pytest.raises(ValueError, match="x.txt"):
        kinematch.load_motion(str(other))
    junk = tmp_path / "junk.kmi"
    junk.write_bytes(b"\0" * 4096)
    with pytest.raises(ValueError, match="junk.kmi"):
        kinematch.Index.load(str(junk))
    with pytest.raises(ValueError, match="(?s)no file could be indexed.*bad.bvh"):
        kinematch.Index.build([str(tmp_path)], out=str(tmp_path / "o.kmi"))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no .bvh or .amc"):
        kinematch.Index.build(empty, out=str(tmp_path / "o.kmi"))
    assert not os.path.exists(tmp_path / "o.kmi")


def test_bad_queries_raise(indexes):
    _, _, index = indexes
    q = hdm05_queries()[0]
    with pytest.raises(ValueError, match="method"):
        index.query(q, method="fast")
    with pytest.raises(ValueError, match="match"):
        index.query(q, match="both")
    with pytest.raises(ValueError, match="min_confidence"):
        index.query(q, min_confidence=2)
    with pytest.raises(TypeError, match="no_such_option"):
        index.query(q, no_such_option=1)
    with pytest.raises(ValueError, match="joint_weights"):
        index.query(q, joint_weights=[1.0, 2.0])
    with pytest.raises(ValueError, match="range"):
        index.query(q, range=(5, 2))
    with pytest.raises(TypeError, match="range"):
        index.query(q, range="10:90")
    with pytest.raises(ValueError, match="past the query"):
        index.query(q, range=(0, 10**6))
    frames = np.zeros((50, 19, 3), np.float32)
    with pytest.raises(ValueError, match="fps"):
        index.query(frames)
    frames[3, 4, 1] = np.nan
    with pytest.raises(ValueError, match="frame 4, joint 4: coordinate nan"):
        index.query(frames, fps=30)
    with pytest.raises(ValueError, match="shape"):
        index.query(np.zeros((50, 19)), fps=30)
    with pytest.raises(ValueError, match="at least 2"):
        index.query(np.zeros((1, 19, 3)), fps=30)
    with pytest.raises(ValueError, match="joints="):
        index.query(np.zeros((50, 7, 3)), fps=30)
    with pytest.raises(ValueError, match="parent"):
        index.query(np.zeros((50, 2, 3)), fps=30, joints=["a", "b"], parents=[1, 0])
    with pytest.raises(ValueError, match="unknown rig"):
        index.query(np.zeros((50, 2, 3)), fps=30, joints=["a", "b"], parents=[-1, 0])  # no body joints
    with pytest.raises(ValueError, match="tau"):
        kinematch.analyze(q, tau=-1)
    with pytest.raises(ValueError, match="feature"):
        kinematch.analyze(q, feature_set="F99")


# ---------------------------------------------------------------------------
# cmake --install puts the module in the interpreter's site directory


def test_install_puts_the_module_in_site_packages(tmp_path):
    cache = open(os.path.join(BUILD, "CMakeCache.txt")).read()
    rel = [l.split("=", 1)[1] for l in cache.splitlines() if l.startswith("KINEMATCH_PYTHON_INSTALL_DIR:")][0]
    prefix = tmp_path / "prefix"
    r = subprocess.run(["cmake", "--install", BUILD, "--prefix", str(prefix)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    site = prefix / rel
    assert glob.glob(str(site / "kinematch*.so"))
    env = dict(os.environ, PYTHONPATH=str(site))
    r = subprocess.run(
        [sys.executable, "-c", "import kinematch; print(kinematch.__file__, kinematch.wire.frame_topic('a'))"],
        capture_output=True, text=True, cwd=str(tmp_path), env=env)
    assert r.returncode == 0, r.stderr
    where, topic = r.stdout.split()
    assert where.startswith(str(site)) and topic == "frame.a"


# ---------------------------------------------------------------------------
# the live wire end to end: `kinematch serve` answers frames that
# wire.encode_frame made with messages that wire.decode reads


def free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_round_trip_through_serve(indexes, tmp_path):
    zmq = pytest.importorskip("zmq", reason="pyzmq (python3-zmq) is not installed")
    cli_path, _, index = indexes
    # Two ports free at once: a closed one may come back from the next call.
    fport = free_port()
    mport = free_port()
    while mport == fport:
        mport = free_port()
    frames_ep = "tcp://127.0.0.1:%d" % fport
    matches_ep = "tcp://127.0.0.1:%d" % mport
    log = tmp_path / "serve.log"
    with open(log, "w") as out:
        serve = subprocess.Popen([CLI, "serve", "--index", cli_path, "--frames", frames_ep, "--matches", matches_ep],
                                 stdout=out, stderr=subprocess.STDOUT)
    ctx = zmq.Context()
    try:
        for _ in range(100):
            if "serving" in log.read_text():
                break
            time.sleep(0.05)
        pub = ctx.socket(zmq.PUB)
        pub.connect(frames_ep)
        sub = ctx.socket(zmq.SUB)
        sub.connect(matches_ep)
        sub.setsockopt(zmq.SUBSCRIBE, b"match.py-live")
        sub.setsockopt(zmq.SUBSCRIBE, b"status.py-live")
        time.sleep(0.5)  # PUB/SUB: let the subscriptions arrive
        # A file the index holds: the live window must find it, at distance ~0.
        # The skeleton rides on the first 10 frames, so that a first frame
        # lost to a late subscription does not leave the session unstarted.
        name = "hdm05/train/7/HDM_bd_lieDownFloor_001_120.amc"
        m = kinematch.load_motion(os.path.join(DATA, name))
        topic = kinematch.wire.frame_topic("py-live").encode()
        got = []
        for seq, frame in enumerate(m.frames):
            pub.send_multipart([topic, kinematch.wire.encode_frame("py-live", seq, m.fps, frame,
                                                                   skeleton=m if seq < 10 else None)])
            if seq % 10 == 9:
                time.sleep(0.01)
            while sub.poll(0):
                got.append(sub.recv_multipart())
        deadline = time.time() + 5
        while time.time() < deadline and not any(b"match." in t for t, _ in got):
            if sub.poll(100):
                got.append(sub.recv_multipart())
    finally:
        serve.terminate()
        serve.wait(timeout=10)
        ctx.destroy(linger=0)
    decoded = [(t.decode(), kinematch.wire.decode(p)) for t, p in got]
    status = [d for t, d in decoded if t == "status.py-live"]
    sets = [d for t, d in decoded if t == "match.py-live"]
    assert status and status[0]["type"] == "session_status" and status[0]["state"] == "accepted"
    assert status[0]["reason"] == "started" and status[0]["session"] == "py-live"
    assert sets, log.read_text()
    for s in sets:
        assert s["type"] == "match_set" and s["session"] == "py-live"
        assert 0 <= s["window_first_seq"] <= s["seq"] < m.num_frames
        assert s["matches"] and all(x["motion"] in index.motions for x in s["matches"])
    best = sets[-1]["matches"][0]
    assert best["motion"] == name and best["label"] == "lieDownFloor" and best["distance"] < 1e-3
