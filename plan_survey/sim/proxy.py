"""A lossy UDP link for tests: drops, duplicates and reorders datagrams (seeded).

    ground station --udpout--> [proxy port] ==impaired==> vehicle port
    ground station <---------- [proxy port] <==impaired== vehicle port

Each datagram (in either direction) is dropped with probability ``drop``; a surviving one
is sent twice with probability ``duplicate``, and delayed by ``reorder_delay_s`` (so that
later datagrams overtake it) with probability ``reorder``. One ``random.Random(seed)``
drives every decision, so a run is reproducible up to thread timing.
"""
from __future__ import annotations

import heapq
import random
import select
import socket
import threading
import time
from typing import Optional


class LossyProxy:
    def __init__(self, target_port: int, *, drop: float = 0.2, duplicate: float = 0.1,
                 reorder: float = 0.1, reorder_delay_s: float = 0.02, seed: int = 0,
                 host: str = "127.0.0.1", listen_port: int = 0):
        self.target = (host, target_port)
        self.drop, self.duplicate, self.reorder = drop, duplicate, reorder
        self.reorder_delay_s = reorder_delay_s
        self.rng = random.Random(seed)
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # faces the GCS
        self.front.bind((host, listen_port))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)    # faces the vehicle
        self.back.bind((host, 0))
        self.front.setblocking(False)
        self.back.setblocking(False)
        self.port = self.front.getsockname()[1]
        self.client: Optional[tuple] = None
        self._heap: list = []
        self._n = 0
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.stats = {"in": 0, "dropped": 0, "duplicated": 0, "reordered": 0}

    @property
    def url(self) -> str:
        return f"udpout:{self.front.getsockname()[0]}:{self.port}"

    def _schedule(self, data: bytes, sock: socket.socket, addr, now: float) -> None:
        self.stats["in"] += 1
        r = self.rng
        if r.random() < self.drop:
            self.stats["dropped"] += 1
            return
        copies = 2 if r.random() < self.duplicate else 1
        if copies == 2:
            self.stats["duplicated"] += 1
        for _ in range(copies):
            delay = 0.0
            if r.random() < self.reorder:
                delay = self.reorder_delay_s * (0.5 + r.random())
                self.stats["reordered"] += 1
            self._n += 1
            heapq.heappush(self._heap, (now + delay, self._n, data, sock, addr))

    def _flush(self, now: float) -> None:
        while self._heap and self._heap[0][0] <= now:
            _, _, data, sock, addr = heapq.heappop(self._heap)
            try:
                sock.sendto(data, addr)
            except OSError:
                pass

    def _run(self) -> None:
        while not self._stop.is_set():
            timeout = 0.005
            if self._heap:
                timeout = max(0.0, min(timeout, self._heap[0][0] - time.monotonic()))
            try:
                ready, _, _ = select.select([self.front, self.back], [], [], timeout)
            except (OSError, ValueError):
                return
            now = time.monotonic()
            for s in ready:
                while True:
                    try:
                        data, addr = s.recvfrom(65535)
                    except (BlockingIOError, OSError):
                        break
                    if s is self.front:
                        self.client = addr
                        self._schedule(data, self.back, self.target, now)
                    elif self.client is not None:
                        self._schedule(data, self.front, self.client, now)
            self._flush(time.monotonic())

    def start(self) -> "LossyProxy":
        self._thread = threading.Thread(target=self._run, name="lossy-proxy", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.front.close()
        self.back.close()

    def __enter__(self) -> "LossyProxy":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
