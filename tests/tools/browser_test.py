#!/usr/bin/env python3
"""tests/tools/browser_test.py: the viewer pages in a real browser.

Headless Chromium, driven over the DevTools protocol (the small WebSocket
client of tools/scripts/ws_client.py, no packages beyond Python's standard
library):
  - `kinematch view QUERY --index` (report) and `kinematch view FILE` pages
    are self-contained (no http:, https:, src= or fetch in them), load with
    no console message, exception or failed load, draw a non-blank skeleton
    in every figure (pixels of the screenshot, PNG decoded here), and moving
    the frame slider changes the figure (and #frame=N opens at step N);
  - `kinematch watch --http` (serve + replay + watch over loopback, free
    ports) serves a live page that loads with no error, shows the session's
    skeleton and its matches, and is updated by Server-Sent Events
    (data-updates grows while the replay runs).
Exit 0 on success, 1 on failure, 77 (ctest SKIP) only when no Chromium can
be found. With --figures DIR the screenshots are also written there
(docs/figures). Every browser call and wait is bounded.
"""
import argparse
import base64
import json
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request
import zlib

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                '..', '..', 'tools', 'scripts'))
from ws_client import RawWs  # noqa: E402

FAILURES = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        FAILURES.append(what)
    return cond


# --- PNG ---------------------------------------------------------------------

def decode_png(data):
    """Returns (width, height, rows) with rows[y] a bytes of RGB triples."""
    assert data[:8] == b'\x89PNG\r\n\x1a\n', 'not a PNG'
    pos, idat, w = 8, b'', 0
    while pos < len(data):
        n, kind = struct.unpack('>I4s', data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b'IHDR':
            w, h, depth, ctype, _, _, interlace = struct.unpack('>IIBBBBB', body)
            assert depth == 8 and ctype in (2, 6) and interlace == 0, 'PNG kind'
            bpp = 3 if ctype == 2 else 4
        elif kind == b'IDAT':
            idat += body
        elif kind == b'IEND':
            break
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pr = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pr) & 255
        prev = line
        if bpp == 4:
            rgb = bytearray()
            for x in range(w):
                rgb += line[4 * x:4 * x + 3]
            rows.append(bytes(rgb))
        else:
            rows.append(bytes(line))
    return w, h, rows


def ink(png, rect):
    """Pixels in rect drawn as skeleton: dark, or the left/right colours."""
    w, h, rows = png
    x0, y0, rw, rh = rect
    n = 0
    for y in range(max(0, y0), min(h, y0 + rh)):
        r = rows[y]
        for x in range(max(0, x0), min(w, x0 + rw)):
            R, G, B = r[3 * x], r[3 * x + 1], r[3 * x + 2]
            if max(R, G, B) < 110 or (R > 150 and G < 90) or (B > 140 and R < 90):
                n += 1
    return n


def differing(a, b, rect):
    w, h, ra = a
    _, _, rb = b
    x0, y0, rw, rh = rect
    n = 0
    for y in range(max(0, y0), min(h, y0 + rh)):
        for x in range(max(0, x0), min(w, x0 + rw)):
            if any(abs(ra[y][3 * x + c] - rb[y][3 * x + c]) > 40 for c in range(3)):
                n += 1
    return n


# --- DevTools protocol over a minimal WebSocket ---------------------------------

class DevTools:
    def __init__(self, chromium, width, height, profile):
        self.proc = subprocess.Popen(
            [chromium, '--headless', '--no-sandbox', '--disable-gpu',
             '--hide-scrollbars', '--no-first-run', '--mute-audio',
             '--remote-debugging-port=0', '--remote-allow-origins=*',
             '--user-data-dir=' + profile,
             '--window-size=%d,%d' % (width, height), 'about:blank'],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 60
        port = None
        while time.time() < deadline and port is None:
            line = self.proc.stderr.readline()
            if not line and self.proc.poll() is not None:
                break
            m = re.search(r'DevTools listening on ws://127\.0\.0\.1:(\d+)/', line)
            if m:
                port = int(m.group(1))
        if port is None:
            raise RuntimeError('chromium did not start its DevTools endpoint')
        # Drain stderr in the background so chromium never blocks on it.
        import threading
        threading.Thread(target=lambda: [None for _ in self.proc.stderr],
                         daemon=True).start()
        targets = json.load(urllib.request.urlopen(
            'http://127.0.0.1:%d/json/list' % port, timeout=30))
        page = [t for t in targets if t.get('type') == 'page'][0]
        url = page['webSocketDebuggerUrl']
        path = url[url.index('/devtools/'):]
        self.ws = RawWs(port, path, timeout=60)
        self.ws.sock.settimeout(60)
        self.next_id = 0
        self.events = []
        self.call('Runtime.enable')
        self.call('Page.enable')
        self.call('Log.enable')
        # The viewport exactly (a headless window's chrome varies by version).
        self.call('Emulation.setDeviceMetricsOverride', width=width, height=height,
                  deviceScaleFactor=1, mobile=False)

    def _recv_message(self):
        return json.loads(self.ws.recv()[2].decode())

    def _send(self, obj):
        self.ws.send(json.dumps(obj))

    def call(self, method, **params):
        self.next_id += 1
        my = self.next_id
        self._send({'id': my, 'method': method, 'params': params})
        while True:
            msg = self._recv_message()
            if msg.get('id') == my:
                if 'error' in msg:
                    raise RuntimeError('%s: %s' % (method, msg['error']))
                return msg.get('result', {})
            if 'method' in msg:
                self.events.append(msg)

    def wait_event(self, method, timeout):
        deadline = time.time() + timeout
        self.ws.sock.settimeout(5)
        try:
            while time.time() < deadline:
                for i, e in enumerate(self.events):
                    if e['method'] == method:
                        del self.events[i]
                        return e
                try:
                    self.events.append(self._recv_message())
                except socket.timeout:
                    pass
        finally:
            self.ws.sock.settimeout(60)
        return None

    def navigate(self, url):
        self.events = [e for e in self.events if e['method'] != 'Page.loadEventFired']
        self.call('Page.navigate', url=url)
        return self.wait_event('Page.loadEventFired', 60) is not None

    def eval(self, expr):
        r = self.call('Runtime.evaluate', expression=expr, returnByValue=True)
        if 'exceptionDetails' in r:
            raise RuntimeError('evaluate %s: %s' % (expr, r['exceptionDetails']))
        return r['result'].get('value')

    def screenshot(self):
        data = base64.b64decode(self.call('Page.captureScreenshot', format='png')['data'])
        return data, decode_png(data)

    def problems(self):
        """Console messages, exceptions and failed loads seen so far."""
        self.call('Runtime.evaluate', expression='1')  # flush queued events
        out = []
        for e in self.events:
            m, p = e['method'], e.get('params', {})
            if m == 'Runtime.consoleAPICalled':
                out.append('console.%s: %s' % (p.get('type'), [a.get('value') for a in p.get('args', [])]))
            elif m == 'Runtime.exceptionThrown':
                out.append('exception: %s' % p.get('exceptionDetails', {}).get('text'))
            elif m == 'Log.entryAdded' and p.get('entry', {}).get('level') in ('error', 'warning'):
                out.append('log: %s' % p['entry'].get('text'))
        return out

    def close(self):
        try:
            self.ws.close()
        finally:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def rects(dt):
    v = dt.eval("document.body.getAttribute('data-skel-rects')") or ''
    return [tuple(int(x) for x in r.split(',')) for r in v.split(';') if r]


def wait_until(fn, timeout, step=0.2):
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(step)
    return None


def free_port():
    s = socket.socket()
    s.bind(('127.0.0.1', 0))
    p = s.getsockname()[1]
    s.close()
    return p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--kinematch', required=True)
    ap.add_argument('--data', default='')
    ap.add_argument('--figures', default='')
    args = ap.parse_args()
    chromium = next((shutil.which(c) for c in ('chromium', 'chromium-browser',
                                               'google-chrome') if shutil.which(c)), None)
    if chromium is None:
        print('SKIP: no chromium found (tools/scripts/setup.sh installs Debian\'s '
              '`chromium`; run it, or apt-get install chromium)')
        return 77
    tmp = tempfile.mkdtemp(prefix='kinematch_browser_')
    K, D = args.kinematch, os.environ.get('KINEMATCH_DATA') or args.data
    bandai = D + '/bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/'
    files = [D + '/hdm05/train/6/HDM_bd_kickLFront1Reps_001_120.amc',
             bandai + 'dataset-1_walk_normal_001.bvh',
             bandai + 'dataset-1_bow_normal_001.bvh',
             D + '/hdm05/train/10/HDM_bd_squat1Reps_001_120.amc']
    query = D + '/hdm05/train/6/HDM_dg_kickLFront1Reps_013_120.amc'
    index = tmp + '/v.kmi'
    subprocess.run([K, 'build', '--quiet', '--out', index] + files, check=True, timeout=300)
    report, single = tmp + '/report.html', tmp + '/file.html'
    subprocess.run([K, 'view', query, '--index', index, '--out', report, '--top', '3'],
                   check=True, timeout=300)
    subprocess.run([K, 'view', bandai + 'dataset-1_bow_normal_001.bvh', '--out', single],
                   check=True, timeout=300)
    procs = []
    dt = None
    try:
        dt = DevTools(chromium, 1080, 500, tmp + '/profile')
        for name, page, figs in (('report', report, 4), ('file', single, 1)):
            html = open(page, encoding='utf-8').read()
            check(not re.search(r'https?:|\bsrc=|fetch\(|XMLHttpRequest|@import', html),
                  '%s: self-contained (no URL, src=, fetch)' % name)
            check(dt.navigate('file://' + page + '#frame=5'), '%s: loads' % name)
            check(dt.eval("document.body.getAttribute('data-ready')") == '1', '%s: script ran' % name)
            check(dt.eval("document.body.getAttribute('data-step')") == '5',
                  '%s: #frame=5 opens at step 5' % name)
            check(dt.eval("document.querySelectorAll('.figure').length") == figs,
                  '%s: %d figures' % (name, figs))
            rs = rects(dt)
            png_a, a = dt.screenshot()
            for i, r in enumerate(rs):
                n = ink(a, r)
                check(n > 150, '%s: skeleton %d is drawn (%d ink pixels)' % (name, i, n))
            steps = dt.eval("parseInt(document.getElementById('slider').max, 10)")
            target = steps * 2 // 3
            got = dt.eval("(function(){var s=document.getElementById('slider');s.value=%d;"
                          "s.dispatchEvent(new Event('input'));"
                          "return document.body.getAttribute('data-step');})()" % target)
            check(got == str(target), '%s: slider moved to step %d (page says %s)' % (name, target, got))
            check(dt.eval("document.getElementById('readout').textContent").startswith(
                'frame %d /' % target), '%s: readout follows the slider' % name)
            png_b, b = dt.screenshot()
            for i, r in enumerate(rs):
                n = differing(a, b, r)
                check(n > 100, '%s: skeleton %d changed with the slider (%d pixels)' % (name, i, n))
            # Orbit: a drag on the first figure turns every figure.
            x, y = rs[0][0] + rs[0][2] // 2, rs[0][1] + rs[0][3] // 2
            dt.call('Input.dispatchMouseEvent', type='mousePressed', x=x, y=y, button='left', clickCount=1)
            dt.call('Input.dispatchMouseEvent', type='mouseMoved', x=x + 120, y=y, button='left')
            dt.call('Input.dispatchMouseEvent', type='mouseReleased', x=x + 120, y=y, button='left', clickCount=1)
            _, c = dt.screenshot()
            n = differing(b, c, rs[-1])
            check(n > 100, '%s: a drag orbits the camera (%d pixels changed)' % (name, n))
            p = dt.problems()
            check(not p, '%s: no console message, exception or failed load %s' % (name, p))
            dt.events = []
            if args.figures:
                os.makedirs(args.figures, exist_ok=True)
                open(os.path.join(args.figures, 'viewer_%s.png' % name), 'wb').write(png_a)

        # The live page: replay (binds) -> serve (connects) -> watch --http.
        pf, pm = free_port(), free_port()
        while pm == pf:  # a closed port may come back from the next call
            pm = free_port()
        fe, me = 'tcp://127.0.0.1:%d' % pf, 'tcp://127.0.0.1:%d' % pm
        log = open(tmp + '/serve.log', 'w')
        procs.append(subprocess.Popen([K, 'serve', '--index', index, '--frames', fe,
                                       '--frames-connect', '--matches', me,
                                       '--stats-every', '0'], stdout=log, stderr=log))
        werr = open(tmp + '/watch.err', 'w')
        procs.append(subprocess.Popen([K, 'watch', '--from', me, '--frames', fe, '--index', index,
                                       '--http', '127.0.0.1:0', '--timeout', '120'],
                                      stdout=subprocess.DEVNULL, stderr=werr))
        procs.append(subprocess.Popen([K, 'replay', query, '--bind', '--to', fe, '--session',
                                       'actor1', '--rate', '1', '--loop'],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))

        def live_port():
            m = re.search(r'http://127\.0\.0\.1:(\d+)/', open(tmp + '/watch.err').read())
            return int(m.group(1)) if m else None
        port = wait_until(live_port, 60)
        if check(port is not None, 'live: watch --http is listening'):
            base = 'http://127.0.0.1:%d' % port

            def state_ready():
                try:
                    s = json.load(urllib.request.urlopen(base + '/state', timeout=10))
                except OSError:
                    return None
                f = s.get('figures', [])
                return s if len(f) >= 2 and f[0].get('frames') and f[1].get('frames') else None
            st = wait_until(state_ready, 90, 0.5)
            check(st is not None, 'live: /state has the session skeleton and a match pose')
            check(dt.navigate(base + '/'), 'live: page loads')
            ok = wait_until(lambda: int(dt.eval(
                "document.body.getAttribute('data-updates') || '0'")) >= 3, 60, 0.3)
            check(bool(ok), 'live: the page received Server-Sent Events updates')
            check(dt.eval("document.querySelectorAll('.figure').length") >= 2,
                  'live: the session and its matches are shown')
            heading = dt.eval("document.querySelector('.figure h2').textContent")
            check(heading == 'session actor1', 'live: first figure is the session (%s)' % heading)
            rs = rects(dt)
            png_l, l = dt.screenshot()
            for i, r in enumerate(rs[:2]):
                n = ink(l, r)
                check(n > 150, 'live: skeleton %d is drawn (%d ink pixels)' % (i, n))
            p = dt.problems()
            check(not p, 'live: no console message, exception or failed load %s' % p)
            if args.figures:
                open(os.path.join(args.figures, 'viewer_live.png'), 'wb').write(png_l)
    finally:
        if dt is not None:
            dt.close()
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    if FAILURES:
        print('%d check(s) failed' % len(FAILURES))
        return 1
    shutil.rmtree(tmp, ignore_errors=True)
    print('all browser checks passed')
    return 0


if __name__ == '__main__':
    sys.exit(main())
