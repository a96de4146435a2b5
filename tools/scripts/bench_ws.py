#!/usr/bin/env python3
"""tools/scripts/bench_ws.py: the latency the WebSocket JSON door adds over
the ZeroMQ binary path, measured in one run by one client.

Each run starts `kinematch serve --http` on INDEX, then streams a real clip
in lock step at its rate (120 Hz for HDM05) as N sessions over ZeroMQ
(FlatBuffers Envelopes from kinematch.wire.encode_frame on a PUB; MatchSets
back on a SUB: libzmq through ctypes) and, at the same ticks, N sessions over
the WebSocket (JSON frames; MatchSets back as JSON). The doors are
interleaved session by session (zmq0, ws0, zmq1, ws1, ..., the order
flipped every tick), so neither door's frames always reach the service
first. Latency of a MatchSet = when the client received it - when the client
sent the frame it ends at (its seq), on the client's monotonic clock: both
doors include encoding, the service and the way back.

The client keeps its own cost per message small and alike on both doors, so
that what is measured is the server's: the ZeroMQ sends and receives are
single libzmq calls; the WebSocket is a minimal RFC 6455 client on a plain
socket here (the frame text built from positions serialised once, a zero
masking key, so a send is one sendall), and each door's receiver is a
thread blocked in a call that releases the GIL (zmq_msg_recv,
socket.recv), stamping the time before decoding. (The tests use Python's
`websockets` as the independent client; this is a benchmark.)

--runs R repeats the whole run (a fresh serve each time) and prints each
run's ZeroMQ p50/p99, WebSocket p50/p99 and the added p50/p99, then the
median of each over the runs and the percentiles of all runs' MatchSets
pooled. --baseline OTHER runs another kinematch binary (an older build)
alternately with --kinematch, R runs each, and reports both.

--hostile makes every other --hostile-period seconds of each run hostile:
another process sends the WebSocket the bad input of tests/tools/ws_test.py
(malformed JSON, a 100 MB message, 10 000 subscriptions, a client that never
reads, half-open connections), --hostile-rate rounds a second, while the
sessions stream; the ZeroMQ latencies of frames sent in hostile periods and
in quiet ones are reported apart (the goal: the ZeroMQ path keeps its
latency meanwhile), with serve's CPU and the attacker's in each.
--hostile-control MS adds control periods in which the attacking process
only spins (MS ms of CPU time per round): on a small shared machine an
attacker's own CPU delays everyone, and the control tells that apart from
what the bad input costs the server. --json appends each run's row as one
JSON object.

  /usr/bin/python3 tools/scripts/bench_ws.py --kinematch build/bin/kinematch \\
      --python build/python --index all.kmi --clip FILE.amc --sessions 8 \\
      --seconds 20 --runs 5 [--hostile]
"""
import argparse
import ctypes
import json
import multiprocessing
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

from ws_client import RawWs

# --- libzmq through ctypes (PUB, SUB, multipart) -----------------------------
ZMQ_PUB, ZMQ_SUB, ZMQ_SNDMORE, ZMQ_SUBSCRIBE, ZMQ_RCVTIMEO = 1, 2, 2, 6, 27


class Zmq:
    def __init__(self):
        self.lib = ctypes.CDLL('libzmq.so.5')
        L = self.lib
        L.zmq_ctx_new.restype = ctypes.c_void_p
        L.zmq_ctx_term.argtypes = [ctypes.c_void_p]
        L.zmq_socket.restype = ctypes.c_void_p
        L.zmq_socket.argtypes = [ctypes.c_void_p, ctypes.c_int]
        L.zmq_connect.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        L.zmq_setsockopt.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_size_t]
        L.zmq_send.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_int]
        L.zmq_msg_init.argtypes = [ctypes.c_void_p]
        L.zmq_msg_recv.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        L.zmq_msg_data.restype = ctypes.c_void_p
        L.zmq_msg_data.argtypes = [ctypes.c_void_p]
        L.zmq_msg_size.restype = ctypes.c_size_t
        L.zmq_msg_size.argtypes = [ctypes.c_void_p]
        L.zmq_msg_more.argtypes = [ctypes.c_void_p]
        L.zmq_msg_close.argtypes = [ctypes.c_void_p]
        L.zmq_close.argtypes = [ctypes.c_void_p]
        self.ctx = L.zmq_ctx_new()

    def socket(self, kind, endpoint, subscribe=None, rcvtimeo=None):
        s = self.lib.zmq_socket(self.ctx, kind)
        linger = ctypes.c_int(0)
        self.lib.zmq_setsockopt(s, 17, ctypes.byref(linger), 4)  # ZMQ_LINGER
        if subscribe is not None:
            b = subscribe.encode()
            self.lib.zmq_setsockopt(s, ZMQ_SUBSCRIBE, b, len(b))
        if rcvtimeo is not None:
            v = ctypes.c_int(rcvtimeo)
            self.lib.zmq_setsockopt(s, ZMQ_RCVTIMEO, ctypes.byref(v), 4)
        assert self.lib.zmq_connect(s, endpoint.encode()) == 0, endpoint
        return s

    def send(self, s, topic, payload):
        self.lib.zmq_send(s, topic, len(topic), ZMQ_SNDMORE)
        self.lib.zmq_send(s, payload, len(payload), 0)

    def recv(self, s):
        """(receive time, [parts]) of one message, or None on timeout."""
        parts = []
        msg = ctypes.create_string_buffer(64)  # zmq_msg_t
        t = None
        while True:
            self.lib.zmq_msg_init(msg)
            if self.lib.zmq_msg_recv(msg, s, 0) < 0:
                self.lib.zmq_msg_close(msg)
                return None
            if t is None:
                t = time.monotonic()
            parts.append(ctypes.string_at(self.lib.zmq_msg_data(msg), self.lib.zmq_msg_size(msg)))
            more = self.lib.zmq_msg_more(msg)
            self.lib.zmq_msg_close(msg)
            if not more:
                return t, parts

    def close(self, *socks):
        for s in socks:
            self.lib.zmq_close(s)
        self.lib.zmq_ctx_term(self.ctx)


def percentile(xs, p):
    xs = sorted(xs)
    if not xs:
        return float('nan')
    k = max(0, min(len(xs) - 1, int(round(p / 100.0 * len(xs) + 0.5)) - 1))
    return xs[k]


# --- the hostile WebSocket clients (tests/tools/ws_test.py's cases) ----------
def hostile_round(port, end, keep):
    """One round of bad input, cut short at `end` (monotonic); `keep`
    collects connections left open (the client that never reads, the
    half-open ones) until the period ends."""
    cases = 0
    try:  # malformed JSON and wrong fields, 200 messages
        ws = RawWs(port)
        for i in range(200):
            ws.send('{"type": "frame", "session": ' if i % 2 else '{"type": "frame", "seq": -1}')
        ws.close()
        cases += 1
    except OSError:
        pass
    if time.monotonic() >= end:
        return cases
    try:  # a 100 MB message: the server closes at its 1 MB bound
        ws = RawWs(port)
        ws.sock.sendall(RawWs.header(1, 100 << 20))
        chunk = b'x' * (1 << 20)
        for _ in range(100):
            ws.sock.sendall(chunk)
        ws.close()
    except OSError:
        cases += 1  # refused: the connection closed before it all went
    if time.monotonic() >= end:
        return cases
    try:  # 10 000 subscriptions (64 taken, then refusals, then closed)
        ws = RawWs(port)
        for i in range(10000):
            if i % 500 == 0 and time.monotonic() >= end:
                break
            ws.send('{"type":"subscribe","session":"h%d"}' % i)
        ws.close()
        cases += 1
    except OSError:
        cases += 1
    try:  # a client that never reads: subscribed to every session
        ws = RawWs(port)
        ws.send('{"type":"subscribe","session":""}')
        keep.append(ws)
        cases += 1
    except OSError:
        pass
    try:  # half-open: upgraded, then silent; and a request never finished
        keep.append(RawWs(port))
        s = socket.create_connection(('127.0.0.1', port), timeout=5)
        s.sendall(b'GET /ws HTTP/1.1\r\nHost: x\r\n')
        keep.append(s)
        cases += 1
    except OSError:
        pass
    return cases


def hostile(port, periods, rate, spin_ms, cases):
    """Runs hostile_round `rate` times a second inside each 'hostile' period
    of `periods` ([start, end, kind] on the monotonic clock), and in each
    'control' one spins for spin_ms of CPU time as often, talking to no one;
    between them closes what it kept open."""
    keep = []
    for start, end, kind in periods:
        while time.monotonic() < start:
            time.sleep(0.01)
        t = start
        while time.monotonic() < end:
            if kind == 'hostile':
                n = hostile_round(port, end, keep)
                with cases.get_lock():
                    cases.value += n
            else:
                until = time.process_time() + spin_ms / 1000.0  # CPU time
                while time.process_time() < until and time.monotonic() < end:
                    pass
            t += 1.0 / rate
            time.sleep(max(0.0, min(t, end) - time.monotonic()))
        for c in keep:
            c.close()
        keep.clear()


def run_once(args, binary, motion, kinematch):
    socks = [socket.socket() for _ in range(2)]
    for s in socks:
        s.bind(('127.0.0.1', 0))
    pf, pm = (s.getsockname()[1] for s in socks)
    for s in socks:
        s.close()
    frames_ep, matches_ep = 'tcp://127.0.0.1:%d' % pf, 'tcp://127.0.0.1:%d' % pm
    tmp = tempfile.mkdtemp(prefix='kinematch_bench_ws_')
    log = open(tmp + '/serve.log', 'w')
    serve = subprocess.Popen([binary, 'serve', '--index', args.index, '--frames', frames_ep,
                              '--matches', matches_ep, '--http', '127.0.0.1:0',
                              '--stats-every', '0'], stdout=log, stderr=log)
    try:
        port = None
        for _ in range(1200):
            m = re.search(r'/ws on port (\d+)', open(tmp + '/serve.log').read())
            if m:
                try:
                    url = 'http://127.0.0.1:%s/healthz' % m.group(1)
                    if urllib.request.urlopen(url, timeout=5).status == 200:
                        port = int(m.group(1))
                        break
                except OSError:
                    pass
            if serve.poll() is not None:
                break
            time.sleep(0.1)
        if port is None:
            raise SystemExit('serve did not start; log in ' + tmp)
        return stream(args, motion, kinematch, port, frames_ep, matches_ep, serve.pid)
    finally:
        serve.send_signal(signal.SIGTERM)
        serve.wait(60)


def cpu_seconds(pid):
    """utime + stime of a process, seconds."""
    with open('/proc/%d/stat' % pid) as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def stream(args, motion, kinematch, port, frames_ep, matches_ep, serve_pid):
    n = args.sessions
    zmq = Zmq()
    pub = zmq.socket(ZMQ_PUB, frames_ep)
    sub = zmq.socket(ZMQ_SUB, matches_ep, subscribe='match.zmq', rcvtimeo=200)
    tx = RawWs(port)
    rx = RawWs(port)
    rx.send(json.dumps({'type': 'subscribe', 'session': 'ws'}))
    assert json.loads(rx.recv()[2]).get('type') == 'subscribed'
    sent = {}  # (session, seq) -> client monotonic send time
    got = {'zmq': [], 'ws': []}  # (send time, latency)
    stop = threading.Event()
    warm_seq = int(args.warmup * motion.fps)

    def zmq_reader():
        while not stop.is_set():
            r = zmq.recv(sub)
            if r is None or len(r[1]) != 2:
                continue
            t, parts = r
            m = kinematch.wire.decode(parts[1])
            if m.get('type') == 'match_set' and m['seq'] > warm_seq:
                t0 = sent.get((m['session'], m['seq']))
                if t0 is not None:
                    got['zmq'].append((t0, t - t0))

    def ws_reader():
        while not stop.is_set():
            try:
                t, _, raw = rx.recv()
            except OSError:
                return
            m = json.loads(raw)
            if 'type' not in m and m['seq'] > warm_seq:
                t0 = sent.get((m['session'], m['seq']))
                if t0 is not None:
                    got['ws'].append((t0, t - t0))

    readers = [threading.Thread(target=zmq_reader, daemon=True),
               threading.Thread(target=ws_reader, daemon=True)]
    for r in readers:
        r.start()
    skeleton = {'joints': list(motion.joints), 'parents': [int(p) for p in motion.parents]}
    # The JSON of each frame's positions, once: a send formats only the head.
    positions = [json.dumps(motion.frames[i].reshape(-1).tolist()) for i in range(motion.num_frames)]
    fps_text = repr(float(motion.fps))
    hostile_periods = []  # [start, end) client times
    time.sleep(1.0)  # subscriptions settle (ZeroMQ's slow joiner)
    period = 1.0 / motion.fps
    ticks = int(args.seconds * motion.fps)
    t_start = time.monotonic() + 0.05
    spawn = multiprocessing.get_context('spawn')
    hostile_cases = spawn.Value('i', 0)
    if args.hostile:
        p, t = args.hostile_period, t_start + args.warmup + args.hostile_period
        kinds = ['hostile', 'control'] if args.hostile_control > 0 else ['hostile']
        while t < t_start + args.seconds:
            hostile_periods.append((t, t + p, kinds[len(hostile_periods) % len(kinds)]))
            t += 2 * p
        # Another process (its own GIL and core share), on the same
        # monotonic clock: the measuring client's threads never wait for it.
        hostile_proc = spawn.Process(
            target=hostile, args=(port, hostile_periods, args.hostile_rate, args.hostile_control,
                                  hostile_cases),
            daemon=True)
        hostile_proc.start()
    cpu = []  # (time, serve's CPU seconds, the hostile process's), every 0.25 s

    def cpu_sampler():
        while not stop.is_set():
            try:
                other = cpu_seconds(hostile_proc.pid) if args.hostile else 0.0
            except OSError:
                other = cpu[-1][2] if cpu else 0.0
            cpu.append((time.monotonic(), cpu_seconds(serve_pid), other))
            time.sleep(0.25)
    sampler = threading.Thread(target=cpu_sampler, daemon=True)
    sampler.start()
    zmq_names = [('zmq%d' % s, b'frame.zmq%d' % s) for s in range(n)]
    ws_names = ['ws%d' % s for s in range(n)]
    for k in range(ticks):
        delay = t_start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        seq = k + 1
        i = k % motion.num_frames
        for s in range(n):
            for door in (('zmq', 'ws') if (k + s) % 2 == 0 else ('ws', 'zmq')):
                if door == 'zmq':
                    name, topic = zmq_names[s]
                    buf = kinematch.wire.encode_frame(name, seq, motion.fps, motion.frames[i],
                                                      motion if k == 0 else None)
                    sent[(name, seq)] = time.monotonic()
                    zmq.send(pub, topic, buf)
                else:
                    name = ws_names[s]
                    text = ('{"type":"frame","session":"%s","seq":%d,"fps":%s,"positions":%s'
                            % (name, seq, fps_text, positions[i]))
                    text += (',"skeleton":%s}' % json.dumps(skeleton)) if k == 0 else '}'
                    sent[(name, seq)] = time.monotonic()
                    tx.send(text)
    time.sleep(1.5)
    if args.hostile:
        hostile_proc.join(30)
    stop.set()
    tx.close()
    rx.close()
    for r in readers:
        r.join()
    sampler.join()
    zmq.close(pub, sub)

    def period_at(t0):
        for a, b, kind in hostile_periods:
            if a <= t0 < b:
                return kind
        return 'quiet'
    row = {'bench': 'ws', 'sessions_per_door': n, 'hz': motion.fps, 'seconds': args.seconds,
           'samples_ms': {door: [1000 * x for t0, x in got[door]] for door in ('zmq', 'ws')}}
    for door in ('zmq', 'ws'):
        xs = [1000 * x for t0, x in got[door]]
        row[door + '_matchsets'] = len(xs)
        row[door + '_p50_ms'] = round(percentile(xs, 50), 3)
        row[door + '_p99_ms'] = round(percentile(xs, 99), 3)
    row['added_p50_ms'] = round(row['ws_p50_ms'] - row['zmq_p50_ms'], 3)
    row['added_p99_ms'] = round(row['ws_p99_ms'] - row['zmq_p99_ms'], 3)
    if args.hostile:
        row['hostile_cases'] = hostile_cases.value
        kinds = ['quiet', 'hostile'] + (['control'] if args.hostile_control > 0 else [])
        # serve's CPU use (cores) over the sampling intervals inside each kind
        # of period, and the attacker's (on the same 2 cores).
        use = {k: [0.0, 0.0, 0.0] for k in kinds}
        t_end = t_start + args.seconds
        for (ta, ca, ha), (tb, cb, hb) in zip(cpu, cpu[1:]):
            kind = period_at(ta)
            if ta >= t_start + args.warmup and tb <= t_end and period_at(tb - 1e-6) == kind:
                use[kind][0] += cb - ca
                use[kind][1] += hb - ha
                use[kind][2] += tb - ta
        for kind in kinds:
            xs = [1000 * x for t0, x in got['zmq'] if period_at(t0) == kind]
            row['zmq_%s_matchsets' % kind] = len(xs)
            row['zmq_%s_p50_ms' % kind] = round(percentile(xs, 50), 3)
            row['zmq_%s_p99_ms' % kind] = round(percentile(xs, 99), 3)
            row['serve_cpu_' + kind] = round(use[kind][0] / max(use[kind][2], 1e-9), 3)
            row['attacker_cpu_' + kind] = round(use[kind][1] / max(use[kind][2], 1e-9), 3)
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--kinematch', required=True)
    ap.add_argument('--python', required=True, help='folder of the kinematch module')
    ap.add_argument('--index', required=True)
    ap.add_argument('--clip', required=True, help='a real file streamed by every session')
    ap.add_argument('--sessions', type=int, default=8, help='per door')
    ap.add_argument('--seconds', type=float, default=20)
    ap.add_argument('--warmup', type=float, default=2, help='seconds not measured')
    ap.add_argument('--runs', type=int, default=1)
    ap.add_argument('--hostile', action='store_true',
                    help='bad WebSocket input in every other period')
    ap.add_argument('--hostile-period', type=float, default=3.0)
    ap.add_argument('--hostile-rate', type=float, default=2.0,
                    help='rounds of bad input a second in a hostile period')
    ap.add_argument('--hostile-control', type=float, default=0, metavar='MS',
                    help='also control periods (hostile, control, ... between quiet ones): '
                    'the attacker spins the CPU MS ms per round instead, talking to no one')
    ap.add_argument('--baseline', default='',
                    help='another kinematch binary, run alternately with --kinematch')
    ap.add_argument('--json', default='', help='append each run\'s row to this file')
    args = ap.parse_args()
    sys.path.insert(0, args.python)
    import kinematch
    sys.setswitchinterval(0.0005)  # a receiver waits less for the GIL
    motion = kinematch.load_motion(args.clip)
    rows = []
    cols = ['zmq_p50_ms', 'zmq_p99_ms', 'ws_p50_ms', 'ws_p99_ms', 'added_p50_ms', 'added_p99_ms']
    if args.hostile:
        cols += ['zmq_quiet_p50_ms', 'zmq_quiet_p99_ms', 'zmq_hostile_p50_ms', 'zmq_hostile_p99_ms',
                 'serve_cpu_quiet', 'serve_cpu_hostile', 'attacker_cpu_hostile']
        if args.hostile_control > 0:
            cols += ['zmq_control_p50_ms', 'zmq_control_p99_ms', 'serve_cpu_control',
                     'attacker_cpu_control']
    def label(c):
        return c[:-3] if c.endswith('_ms') else c
    binaries = [('test', args.kinematch)]
    if args.baseline:
        binaries.append(('baseline', args.baseline))
    for r in range(args.runs):
        # With --baseline, the two binaries alternate, first one then the
        # other, so that the machine's load drifts over both alike.
        for name, path in (binaries if r % 2 == 0 else binaries[::-1]):
            row = run_once(args, path, motion, kinematch)
            row['run'], row['binary'] = r + 1, name
            rows.append(row)
            print('run %d%s: MatchSets zmq %d ws %d; '
                  % (r + 1, ' ' + name if args.baseline else '', row['zmq_matchsets'],
                     row['ws_matchsets'])
                  + ' '.join('%s %.3f' % (label(c), row[c]) for c in cols)
                  + ('; hostile cases %d (zmq %d quiet / %d hostile MatchSets)'
                     % (row['hostile_cases'], row['zmq_quiet_matchsets'],
                        row['zmq_hostile_matchsets']) if args.hostile else ''), flush=True)
            if args.json:
                with open(args.json, 'a') as f:
                    f.write(json.dumps({k: v for k, v in row.items() if k != 'samples_ms'}) + '\n')
    for name, path in binaries:
        mine = [r for r in rows if r['binary'] == name]
        print()
        print('%s: %s' % (name, path))
        print('%-6s' % 'run' + ''.join('%21s' % label(c) for c in cols))
        for row in mine:
            print('%-6d' % row['run'] + ''.join('%21.3f' % row[c] for c in cols))
        print('%-6s' % 'median'
              + ''.join('%21.3f' % statistics.median(r[c] for r in mine) for c in cols))
        # Every run's MatchSets together: a p99 of R times the samples.
        pooled = {door: [x for r in mine for x in r['samples_ms'][door]] for door in ('zmq', 'ws')}
        z50, z99 = percentile(pooled['zmq'], 50), percentile(pooled['zmq'], 99)
        w50, w99 = percentile(pooled['ws'], 50), percentile(pooled['ws'], 99)
        print('pooled (%d + %d MatchSets): ZeroMQ p50 %.3f p99 %.3f, WebSocket p50 %.3f p99 %.3f, '
              'added p50 %+.3f p99 %+.3f ms' % (len(pooled['zmq']), len(pooled['ws']), z50, z99,
                                                 w50, w99, w50 - z50, w99 - z99))
    return 0


if __name__ == '__main__':
    sys.exit(main())
