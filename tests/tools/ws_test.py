#!/usr/bin/env python3
"""tests/tools/ws_test.py: `serve --http`'s WebSocket (GET /ws) through an
independent client: Python's `websockets` (Debian python3-websockets), not
the server's Boost.Beast.

  - Same answers through both doors: one real file streamed (at a quarter
    of its frame rate, the fps it carries unchanged) as JSON frames over the WebSocket (session ws1) and, in the same
    serve at the same time, by `kinematch replay` over ZeroMQ (session zmq1,
    read back by `kinematch watch --json`) gives the same MatchSets (serve
    with --rate 0 --interval-spread 0: MatchSets on interval closes only, on
    the same frames for both sessions): the
    same windows, motions, frames, and distances to 1e-4.
  - Binary frames: the same file as FlatBuffers Envelopes
    (kinematch.wire.encode_frame) gives MatchSets too.
  - Bad input is refused or dropped with a reason, and /healthz and the
    ZeroMQ session keep working: malformed JSON, a field of the wrong type,
    a 100 MB message (closed 1009, RSS of serve grows < 16 MB), 10 000
    subscriptions (64 taken, the rest refused, then closed), a client that
    never reads (dropped as a slow consumer), a half-open connection
    (closed after the idle timeout).
  - CURVE on: a loopback --http still takes WebSocket frames (handed to
    the service in process: no key) and relays MatchSets; a non-loopback
    one (--http-any 0.0.0.0) refuses /ws with 403.
  - Endpoints connected (serve behind a proxy): /ws still takes frames and
    relays MatchSets (the gateway needs no ZeroMQ socket).
Positions come from kinematch.load_motion (the loader replay uses), so the
two doors see the same floats. Exit 0 on success, 1 on failure.
"""
import argparse
import asyncio
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

FAILURES = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        FAILURES.append(what)
    return cond


def free_ports(n):
    socks, ports = [], []
    for _ in range(n):
        s = socket.socket()
        s.bind(('127.0.0.1', 0))
        socks.append(s)
        ports.append(s.getsockname()[1])
    for s in socks:
        s.close()
    return ports


def wait_until(fn, seconds, step=0.1):
    end = time.time() + seconds
    while time.time() < end:
        v = fn()
        if v:
            return v
        time.sleep(step)
    return None


def healthz_ms(port):
    t0 = time.time()
    try:
        with urllib.request.urlopen('http://127.0.0.1:%d/healthz' % port, timeout=5) as r:
            ok = r.status == 200
    except (urllib.error.URLError, OSError):
        return None
    return (time.time() - t0) * 1000 if ok else None


def rss_kb(pid):
    for line in open('/proc/%d/status' % pid):
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    return 0


def frame_json(session, seq, motion, i, skeleton):
    m = {'type': 'frame', 'session': session, 'seq': seq, 'fps': motion.fps,
         'positions': motion.frames[i].reshape(-1).tolist()}
    if skeleton:
        m['skeleton'] = {'joints': list(motion.joints), 'parents': [int(p) for p in motion.parents]}
    return json.dumps(m)


async def stream_file(ws, session, motion, binary, wire, rate=1.0):
    """Sends every frame at `rate` x the file's rate (seq 1.., as replay)."""
    t0 = time.monotonic()
    period = 1.0 / (motion.fps * rate)
    for i in range(motion.num_frames):
        seq = i + 1
        if binary:
            await ws.send(wire.encode_frame(session, seq, motion.fps, motion.frames[i],
                                            motion if i == 0 else None))
        else:
            await ws.send(frame_json(session, seq, motion, i, i == 0))
        delay = t0 + (i + 1) * period - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)


def same_sets(a, b):
    """Whether two MatchSets (watch --json objects) carry the same answer."""
    if a['window_first_seq'] != b['window_first_seq'] or a['window_frames'] != b['window_frames']:
        return False
    if len(a['matches']) != len(b['matches']):
        return False
    for x, y in zip(a['matches'], b['matches']):
        if (x['motion'], x['start'], x['end']) != (y['motion'], y['start'], y['end']):
            return False
        if abs(x['distance'] - y['distance']) > 1e-4:
            return False
    return True


async def collect(ws, into, stop):
    """Every message of the WebSocket into `into` until `stop` is set."""
    while not stop.is_set():
        try:
            msg = await asyncio.wait_for(ws.recv(), 0.2)
        except asyncio.TimeoutError:
            continue
        into.append(json.loads(msg))


async def run(args, port, fe, tmp):
    import websockets
    sys.path.insert(0, args.python)
    import kinematch
    motion = kinematch.load_motion(args.query)
    url = 'ws://127.0.0.1:%d/ws' % port

    # --- same answers: JSON over the WebSocket vs replay over ZeroMQ -------
    watch_out = open(tmp + '/watch.jsonl', 'w')
    watch = subprocess.Popen([args.kinematch, 'watch', '--from', args.matches, '--json',
                              '--session', 'zmq1'], stdout=watch_out,
                             stderr=subprocess.DEVNULL)
    got = []
    async with websockets.connect(url, max_size=1 << 24) as ws:
        await ws.send(json.dumps({'type': 'subscribe', 'session': 'ws1'}))
        reply = json.loads(await ws.recv())
        check(reply == {'type': 'subscribed', 'session': 'ws1'}, 'subscribe is acknowledged (%s)' % reply)
        await asyncio.sleep(0.5)  # watch's subscription reaches the PUB
        stop = asyncio.Event()
        reader = asyncio.ensure_future(collect(ws, got, stop))
        # A quarter of real time: the frames' own fps drives the analysis,
        # so the answers are the same, and a session's frames rarely arrive
        # while its last task still runs (which would fold two requests into
        # one MatchSet on one door and not on the other).
        replay = subprocess.Popen([args.kinematch, 'replay', args.query, '--to', fe,
                                   '--session', 'zmq1', '--rate', '0.25'],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        await stream_file(ws, 'ws1', motion, False, None, 0.25)
        await asyncio.get_event_loop().run_in_executor(None, replay.wait)
        await asyncio.sleep(2.0)  # the last searches
        stop.set()
        await reader
    watch.send_signal(signal.SIGTERM)
    watch.wait(10)
    watch_out.close()
    ws_sets = [m for m in got if 'type' not in m and m.get('session') == 'ws1']
    zmq_sets = [json.loads(l) for l in open(tmp + '/watch.jsonl') if l.strip()]
    zmq_sets = [m for m in zmq_sets if 'type' not in m]
    statuses = [m for m in got if m.get('type') == 'status']
    check(any(s['state'] == 'accepted' for s in statuses),
          'the WebSocket session is accepted (SessionStatus relayed as JSON)')
    check(len(ws_sets) >= 3 and len(zmq_sets) >= 3,
          'MatchSets through both doors (%d over the WebSocket, %d over ZeroMQ)' %
          (len(ws_sets), len(zmq_sets)))
    keys = ['session', 'seq', 'capture_time_us', 'window_first_seq', 'window_frames', 'reason', 'matches']
    check(all(list(m.keys()) == keys for m in ws_sets + zmq_sets),
          'a MatchSet has exactly the fields of watch --json, in its order')
    by_seq_ws = {(m['seq'], m['reason']): m for m in ws_sets}
    by_seq_zmq = {(m['seq'], m['reason']): m for m in zmq_sets}
    common = sorted(set(by_seq_ws) & set(by_seq_zmq))
    # A set may be coalesced into a later window on one door and not on the
    # other (a worker was busy: on a loaded machine even at a quarter of
    # real time): compare the sets both doors have, at least 3 and half.
    check(len(common) >= max(3, 0.5 * min(len(ws_sets), len(zmq_sets))),
          '%d of %d / %d MatchSets at the same seq' % (len(common), len(ws_sets), len(zmq_sets)))
    differ = [k for k in common if not same_sets(by_seq_ws[k], by_seq_zmq[k])]
    check(not differ, 'the same windows, motions, frames and distances (1e-4) at every common seq'
          + (' (differ at %s)' % differ[:5] if differ else ''))
    if common:
        top = by_seq_ws[common[-1]]['matches']
        print('     last common set, top match: %s' % (top[0]['motion'] if top else 'none'))

    # --- binary Envelopes --------------------------------------------------
    got_b = []
    async with websockets.connect(url) as ws:
        await ws.send(json.dumps({'type': 'subscribe', 'session': 'bin'}))
        await ws.recv()
        stop = asyncio.Event()
        reader = asyncio.ensure_future(collect(ws, got_b, stop))
        await stream_file(ws, 'bin1', motion, True, kinematch.wire)
        await asyncio.sleep(1.5)
        stop.set()
        await reader
    bin_sets = [m for m in got_b if 'type' not in m and m['session'] == 'bin1']
    check(len(bin_sets) >= 3, 'binary Envelope frames give MatchSets (%d)' % len(bin_sets))

    # --- bad input ---------------------------------------------------------
    pid = int(open(tmp + '/serve.pid').read())
    loop_replay = subprocess.Popen([args.kinematch, 'replay', args.query, '--to', fe,
                                    '--session', 'steady', '--rate', '1', '--loop'],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        async with websockets.connect(url) as ws:
            for bad, want in (('{not json', 'malformed JSON'),
                              ('[1,2]', 'a message must be a JSON object'),
                              ('{"type":"frame","session":"x","seq":-1,"fps":120,"positions":[]}',
                               '"seq" must be an unsigned integer'),
                              ('{"type":"dance","session":"x"}', 'unknown "type"'),
                              ('[' * 100000, 'JSON nested deeper')):
                await ws.send(bad)
                r = json.loads(await ws.recv())
                check(r.get('type') == 'error' and r.get('error', '').startswith(want),
                      'refused with a reason: %s... -> %s' % (bad[:24], r))
        # 100 MB in one message.
        before = rss_kb(pid)
        code = None
        try:
            async with websockets.connect(url, max_size=None) as ws:
                await ws.send('x' * (100 << 20))
                await ws.recv()
        except websockets.exceptions.ConnectionClosed as e:
            code = e.code
        except OSError:
            code = 'reset'
        after = rss_kb(pid)
        check(code in (1009, 'reset', 1006), 'a 100 MB message closes the connection (%s)' % code)
        check(after - before < 16 << 10, 'serve RSS grew %d kB (< 16 MB) for it' % (after - before))
        # 10 000 subscriptions.
        subscribed, refused, closed = 0, 0, None
        try:
            async with websockets.connect(url) as ws:
                for i in range(10000):
                    await ws.send(json.dumps({'type': 'subscribe', 'session': 'p%d' % i}))
                while True:
                    r = json.loads(await asyncio.wait_for(ws.recv(), 10))
                    subscribed += r.get('type') == 'subscribed'
                    refused += r.get('type') == 'error'
        except websockets.exceptions.ConnectionClosed as e:
            closed = (e.code, e.reason)
        except (asyncio.TimeoutError, OSError):
            pass
        check(subscribed == 64 and refused >= 1 and closed is not None and
              'too many refused' in (closed[1] or ''),
              '10 000 subscriptions: %d taken, %d refused, then closed %s' % (subscribed, refused, closed))
        # A client that never reads: its replies pile up until it is dropped.
        healthy = []
        dropped = False
        try:
            async with websockets.connect(url, max_queue=1, read_limit=1 << 12,
                                          write_limit=1 << 12) as ws:
                long_prefix = 'q' * 120
                for i in range(200000):
                    await ws.send('{"type":"subscribe","session":"%s"}' % long_prefix)
                    if i % 20000 == 0:
                        healthy.append(healthz_ms(port))
                # Still not reading: on a loaded machine the server may not
                # have worked through the sends yet, and the kernel's socket
                # buffers hide its close from a client that does not read.
                # The server's word is its log; give it 15 s.
                for _ in range(75):
                    if 'slow consumer' in open(tmp + '/serve.log').read():
                        break
                    await asyncio.sleep(0.2)
        except (websockets.exceptions.ConnectionClosed, OSError):
            dropped = True
        log = open(tmp + '/serve.log').read()
        check('slow consumer' in log,
              'a client that never reads is dropped as a slow consumer '
              '(the client saw the close: %s)' % dropped)
        check(all(h is not None and h < 1000 for h in healthy),
              '/healthz answers meanwhile (%s ms)' % [round(h or -1) for h in healthy])
        # Half-open: the upgrade, then silence (no data, no pong).
        s = socket.create_connection(('127.0.0.1', port))
        s.sendall(b'GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n'
                  b'Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n')
        s.settimeout(20)
        t0 = time.time()
        data, closed_at = b'', None
        try:
            while True:
                chunk = s.recv(4096)
                if not chunk:
                    closed_at = time.time() - t0
                    break
                data += chunk
        except OSError:
            closed_at = time.time() - t0
        s.close()
        check(data.startswith(b'HTTP/1.1 101') and closed_at is not None and closed_at < 10,
              'a half-open WebSocket is closed after the idle timeout (%.1f s)' % (closed_at or -1))
        # The ZeroMQ session kept going through all of it.
        sessions = json.load(urllib.request.urlopen('http://127.0.0.1:%d/sessions' % port, timeout=5))
        steady = [x for x in sessions['sessions'] if x['name'] == 'steady']
        check(steady and steady[0]['idle_seconds'] < 1.0,
              'the ZeroMQ session kept streaming (%s)' % steady)
    finally:
        loop_replay.send_signal(signal.SIGTERM)
        loop_replay.wait(10)


def start_serve(args, tmp, name, extra):
    """A serve --http; returns (process, http port or None, frames endpoint)."""
    pf, pm = free_ports(2)
    fe, me = 'tcp://127.0.0.1:%d' % pf, 'tcp://127.0.0.1:%d' % pm
    log = open('%s/%s.log' % (tmp, name), 'w')
    p = subprocess.Popen([args.kinematch, 'serve', '--index', args.index, '--frames', fe,
                          '--matches', me, '--stats-every', '0'] + extra,
                         stdout=log, stderr=log)

    def http_port():
        m = re.search(r'/ws on port (\d+)', open('%s/%s.log' % (tmp, name)).read())
        return int(m.group(1)) if m else None
    return p, wait_until(http_port, 30), fe


def stop(p):
    p.send_signal(signal.SIGTERM)
    try:
        p.wait(20)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


async def curve_checks(args, tmp):
    import websockets
    sys.path.insert(0, args.python)
    import kinematch
    motion = kinematch.load_motion(args.query)
    keys = tmp + '/keys'
    os.makedirs(keys + '/authorized')
    for k in ('server', 'authorized/client'):
        subprocess.run([args.kinematch, 'keygen', keys + '/' + k], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    curve = ['--curve-secret', keys + '/server.secret', '--curve-authorized', keys + '/authorized']
    p, port, _ = start_serve(args, tmp, 'curve', curve + ['--http', '127.0.0.1:0'])
    try:
        ok = port is not None and wait_until(lambda: healthz_ms(port), 30) is not None
        check(ok, 'CURVE serve --http on loopback is up')
        got = []
        if ok:
            async with websockets.connect('ws://127.0.0.1:%d/ws' % port) as ws:
                await ws.send(json.dumps({'type': 'subscribe', 'session': 'c1'}))
                await ws.recv()
                stop_ev = asyncio.Event()
                reader = asyncio.ensure_future(collect(ws, got, stop_ev))
                await stream_file(ws, 'c1', motion, False, None)
                await asyncio.sleep(1.5)
                stop_ev.set()
                await reader
        sets = [m for m in got if 'type' not in m]
        check(len(sets) >= 3 and any(m.get('type') == 'status' for m in got),
              'CURVE on, loopback: WebSocket frames go in and MatchSets come back (%d)' % len(sets))
    finally:
        stop(p)
    p, port, _ = start_serve(args, tmp, 'curve_any',
                             curve + ['--http', '0.0.0.0:0', '--http-any'])
    try:
        code = None
        if port is not None and wait_until(lambda: healthz_ms(port), 30) is not None:
            try:
                async with websockets.connect('ws://127.0.0.1:%d/ws' % port):
                    code = 101
            except websockets.exceptions.InvalidStatusCode as e:
                code = e.status_code
        check(code == 403, 'CURVE on, --http-any 0.0.0.0: /ws is refused (%s)' % code)
    finally:
        stop(p)


async def connect_checks(args, tmp):
    """Behind a proxy (serve connects both endpoints, here to nothing): the
    WebSocket is a door of its own, frames in and MatchSets out."""
    import websockets
    sys.path.insert(0, args.python)
    import kinematch
    motion = kinematch.load_motion(args.query)
    p, port, _ = start_serve(args, tmp, 'connect', ['--frames-connect', '--matches-connect',
                                                    '--http', '127.0.0.1:0'])
    try:
        ok = port is not None and wait_until(lambda: healthz_ms(port), 30) is not None
        check(ok, 'serve --frames-connect --matches-connect --http is up')
        got = []
        if ok:
            async with websockets.connect('ws://127.0.0.1:%d/ws' % port) as ws:
                await ws.send(json.dumps({'type': 'subscribe', 'session': 'p1'}))
                await ws.recv()
                stop_ev = asyncio.Event()
                reader = asyncio.ensure_future(collect(ws, got, stop_ev))
                await stream_file(ws, 'p1', motion, False, None)
                await asyncio.sleep(1.5)
                stop_ev.set()
                await reader
        sets = [m for m in got if 'type' not in m]
        check(len(sets) >= 3 and all(m['session'] == 'p1' for m in sets),
              'endpoints connected (a proxy\'s): WebSocket frames go in and MatchSets '
              'come back (%d)' % len(sets))
    finally:
        stop(p)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--kinematch', required=True)
    ap.add_argument('--python', required=True, help='folder of the kinematch module')
    ap.add_argument('--data', default='')
    args = ap.parse_args()
    try:
        import websockets  # noqa: F401
        sys.path.insert(0, args.python)
        import kinematch  # noqa: F401
    except ImportError as e:
        print('SKIP: %s (python3-websockets, python3-numpy and the module are needed)' % e)
        return 77
    D = os.environ.get('KINEMATCH_DATA') or args.data
    bandai = D + '/bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/'
    files = [D + '/hdm05/train/6/HDM_bd_kickLFront1Reps_001_120.amc',
             bandai + 'dataset-1_walk_normal_001.bvh',
             bandai + 'dataset-1_bow_normal_001.bvh',
             D + '/hdm05/train/10/HDM_bd_squat1Reps_001_120.amc']
    args.query = D + '/hdm05/train/6/HDM_dg_kickLFront1Reps_013_120.amc'
    tmp = tempfile.mkdtemp(prefix='kinematch_ws_')
    index = tmp + '/ws.kmi'
    subprocess.run([args.kinematch, 'build', '--quiet', '--out', index] + files, check=True,
                   timeout=300)
    pf, pm = free_ports(2)
    fe, args.matches = 'tcp://127.0.0.1:%d' % pf, 'tcp://127.0.0.1:%d' % pm
    log = open(tmp + '/serve.log', 'w')
    serve = subprocess.Popen([args.kinematch, 'serve', '--index', index, '--frames', fe,
                              '--matches', args.matches, '--http', '127.0.0.1:0',
                              '--http-timeout', '1', '--rate', '0', '--interval-spread', '0',
                              '--stats-every', '0'],
                             stdout=log, stderr=log)
    open(tmp + '/serve.pid', 'w').write(str(serve.pid))
    try:
        def http_port():
            m = re.search(r'/ws on port (\d+)', open(tmp + '/serve.log').read())
            return int(m.group(1)) if m else None
        port = wait_until(http_port, 30)
        if check(port is not None, 'serve --http is listening') and \
                check(wait_until(lambda: healthz_ms(port), 30) is not None, '/healthz is 200'):
            asyncio.run(run(args, port, fe, tmp))
    finally:
        stop(serve)
    args.index = index
    asyncio.run(curve_checks(args, tmp))
    asyncio.run(connect_checks(args, tmp))
    if FAILURES:
        print('%d check(s) failed; serve log in %s' % (len(FAILURES), tmp))
        return 1
    print('all WebSocket checks passed')
    return 0


if __name__ == '__main__':
    sys.exit(main())
