"""tools/scripts/ws_client.py: a minimal WebSocket client (RFC 6455) on a
plain socket, standard library only: the client of tools/scripts/bench_ws.py
(and its hostile cases) and of tests/tools/browser_test.py's DevTools
connection.

Thread safety: send() may be called from several threads (one lock); one
thread receives.
"""
import base64
import os
import socket
import struct
import threading
import time


class RawWs:
    """Client side of one WebSocket: text sends with a zero masking key (a
    valid key that leaves the payload as it is), blocking receives."""

    def __init__(self, port, path='/ws', timeout=10):
        self.sock = socket.create_connection(('127.0.0.1', port), timeout=timeout)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(('GET %s HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nUpgrade: websocket\r\n'
                           'Connection: Upgrade\r\nSec-WebSocket-Key: %s\r\n'
                           'Sec-WebSocket-Version: 13\r\n\r\n' % (path, port, key)).encode())
        head = b''
        while b'\r\n\r\n' not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise OSError('closed during the handshake')
            head += chunk
        status = head.split(b'\r\n', 1)[0]
        if b' 101 ' not in status:
            raise OSError('no upgrade: ' + status.decode(errors='replace'))
        self.buf = head.split(b'\r\n\r\n', 1)[1]
        self.send_lock = threading.Lock()
        self.sock.settimeout(None)

    @staticmethod
    def header(opcode, n):
        if n < 126:
            return struct.pack('!BB', 0x80 | opcode, 0x80 | n) + b'\0\0\0\0'
        if n < 65536:
            return struct.pack('!BBH', 0x80 | opcode, 0x80 | 126, n) + b'\0\0\0\0'
        return struct.pack('!BBQ', 0x80 | opcode, 0x80 | 127, n) + b'\0\0\0\0'

    def send(self, data, opcode=1):
        if isinstance(data, str):
            data = data.encode()
        with self.send_lock:
            self.sock.sendall(self.header(opcode, len(data)) + data)

    def _need(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 16)
            if not chunk:
                raise OSError('closed')
            self.buf += chunk

    def recv(self):
        """(receive time, opcode, payload) of the next data message; pings
        are answered. Raises OSError when the connection closes."""
        while True:
            self._need(2)
            b0, b1 = self.buf[0], self.buf[1]
            n, at = b1 & 0x7f, 2
            if n == 126:
                self._need(4)
                n, at = struct.unpack('!H', self.buf[2:4])[0], 4
            elif n == 127:
                self._need(10)
                n, at = struct.unpack('!Q', self.buf[2:10])[0], 10
            self._need(at + n)
            t = time.monotonic()
            payload, self.buf = self.buf[at:at + n], self.buf[at + n:]
            opcode = b0 & 0x0f
            if opcode == 9:
                self.send(payload, opcode=10)  # pong
            elif opcode == 8:
                raise OSError('closed by the server')
            elif opcode in (1, 2):
                return t, opcode, payload

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass
