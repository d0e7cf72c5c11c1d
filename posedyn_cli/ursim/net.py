"""Non-blocking TCP plumbing: listeners and connections on one selector, polled by the
emulator's single thread between its controller periods.

Writes never block the control loop: what the socket does not take at once waits in the
connection's buffer and goes out when the socket is writable; a client that stops reading
until :data:`MAX_BUFFER` bytes are waiting is disconnected (logged).
"""

from __future__ import annotations

import contextlib
import selectors
import socket
from collections.abc import Callable

from posedyn_cli.ursim.controller import log

#: Bytes a connection may have waiting to be sent before the client counts as gone.
MAX_BUFFER = 8 * 1024 * 1024


class Connection:
    """One accepted client. Subclasses implement :meth:`on_data`."""

    def __init__(self, net: Net, sock: socket.socket, service: str) -> None:
        self.net = net
        self.sock = sock
        self.service = service
        host, port = sock.getpeername()[:2]
        self.peer = f"{host}:{port}"
        self._out = bytearray()
        self.closed = False

    def on_data(self, data: bytes) -> None:
        """Bytes received."""
        raise NotImplementedError

    def on_close(self) -> None:
        """The connection has closed (either side)."""

    def send(self, data: bytes) -> None:
        """Queue bytes for the client (sent at once as far as the socket takes them)."""
        if self.closed:
            return
        if not self._out:
            try:
                n = self.sock.send(data)
            except (BlockingIOError, InterruptedError):
                n = 0
            except OSError:
                self.close()
                return
            data = data[n:]
            if not data:
                return
        self._out += data
        if len(self._out) > MAX_BUFFER:
            log(f"{self.service} client {self.peer} stopped reading: disconnected")
            self.close()
            return
        self.net.want_write(self, True)

    def flush(self) -> None:
        """Send what is waiting (the socket is writable)."""
        try:
            n = self.sock.send(self._out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self.close()
            return
        del self._out[:n]
        if not self._out:
            self.net.want_write(self, False)

    def close(self) -> None:
        """Close the connection."""
        if self.closed:
            return
        self.closed = True
        self.net.forget(self)
        with contextlib.suppress(OSError):
            self.sock.close()
        self.on_close()


class Net:
    """The selector with every listener and connection."""

    def __init__(self) -> None:
        self.sel = selectors.DefaultSelector()
        self.connections: list[Connection] = []
        self._listeners: list[socket.socket] = []

    def listen(
        self,
        host: str,
        port: int,
        service: str,
        factory: Callable[[Net, socket.socket], Connection],
    ) -> int:
        """Listen on ``host:port`` (0: any free port); returns the port."""
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            s.close()
            raise
        s.listen(8)
        s.setblocking(False)
        self.sel.register(s, selectors.EVENT_READ, ("listen", service, factory))
        self._listeners.append(s)
        return int(s.getsockname()[1])

    def want_write(self, conn: Connection, on: bool) -> None:
        """Watch a connection for writability (it has bytes waiting) or stop."""
        if conn.closed:
            return
        ev = selectors.EVENT_READ | (selectors.EVENT_WRITE if on else 0)
        self.sel.modify(conn.sock, ev, ("conn", conn))

    def forget(self, conn: Connection) -> None:
        """Drop a closing connection from the selector."""
        with contextlib.suppress(KeyError, ValueError):
            self.sel.unregister(conn.sock)
        if conn in self.connections:
            self.connections.remove(conn)

    def poll(self, timeout: float) -> None:
        """Handle what is ready within ``timeout`` s (accepts, reads, pending writes)."""
        for key, events in self.sel.select(max(0.0, timeout)):
            tag = key.data
            if tag[0] == "listen":
                _, service, factory = tag
                try:
                    sock, _ = key.fileobj.accept()  # type: ignore[union-attr]
                except (BlockingIOError, InterruptedError):
                    continue
                sock.setblocking(False)
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                conn = factory(self, sock)
                self.connections.append(conn)
                self.sel.register(sock, selectors.EVENT_READ, ("conn", conn))
                continue
            conn = tag[1]
            if events & selectors.EVENT_WRITE and not conn.closed:
                conn.flush()
            if events & selectors.EVENT_READ and not conn.closed:
                try:
                    data = conn.sock.recv(65536)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:
                    conn.close()
                    continue
                if not data:
                    conn.close()
                else:
                    conn.on_data(data)

    def drop_all(self, stop_listening: bool) -> int:
        """Close every connection (and the listeners too if ``stop_listening``); returns
        how many connections were closed."""
        n = len(self.connections)
        for c in list(self.connections):
            c.close()
        if stop_listening:
            self.close_listeners()
        return n

    def close_listeners(self) -> None:
        """Stop accepting connections."""
        for s in self._listeners:
            with contextlib.suppress(KeyError, ValueError):
                self.sel.unregister(s)
            s.close()
        self._listeners.clear()

    def close(self) -> None:
        """Close everything."""
        self.drop_all(stop_listening=True)
        self.sel.close()
