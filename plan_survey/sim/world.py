"""The simulator process: vehicles, their UDP ports, and a clock faster than real time.

Each vehicle LISTENS on its own UDP port (like PX4 SITL / ArduPilot SITL, ``udpin``); a
ground station reaches it with ``udpout:127.0.0.1:PORT`` (MAVSDK: ``udpout://...``). The
vehicle answers every address that has sent it a packet (telemetry), and the requester
only for mission-protocol and command replies.

Clock: one thread advances simulated time by ``speedup`` × the elapsed wall time, in fixed
physics steps of ``dt_s`` simulated seconds; if the CPU cannot keep up, simulated time runs
slower than asked (``achieved_speedup`` says how fast it really ran) rather than the step
growing. ``pause_at(t)`` stops the clock exactly at simulated time t (used for synchronised
starts); message handling goes on while paused.
"""
from __future__ import annotations

import errno
import select
import socket
import threading
import time
from typing import Optional

from .vehicle import SimVehicle


class PortInUse(OSError):
    pass


class SimWorld:
    """Several :class:`SimVehicle` in one process, each on ``(host, port)``."""

    def __init__(self, *, speedup: float = 1.0, dt_s: float = 0.05, host: str = "127.0.0.1"):
        if speedup <= 0:
            raise ValueError("speedup must be > 0")
        self.speedup = float(speedup)
        self.dt_s = float(dt_s)
        self.host = host
        self.vehicles: list[SimVehicle] = []
        self.sockets: list[socket.socket] = []
        self.ports: list[int] = []
        self.sim_t = 0.0
        self.lock = threading.RLock()
        self._thread: Optional[threading.Thread] = None
        self._stop = threading.Event()
        self._pause_at: Optional[float] = None
        self._paused = threading.Event()
        self._wall_start = None
        self._wall_run_s = 0.0
        self.steps = 0
        self._target = 0.0
        self.error: Optional[BaseException] = None
        self._run_since: Optional[float] = None

    # ------------------------------------------------------------------ setup
    def add_vehicle(self, vehicle: SimVehicle, port: int = 0) -> int:
        """Bind the vehicle's UDP port (0: a free one); returns the port.

        Raises PortInUse if the port is taken (no SO_REUSEADDR: a clash must be seen).
        """
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self.host, port))
        except OSError as exc:
            sock.close()
            if exc.errno == errno.EADDRINUSE:
                raise PortInUse(exc.errno, f"UDP port {port} on {self.host} is already in use")
            raise
        sock.setblocking(False)
        bound = sock.getsockname()[1]

        def sendto(data: bytes, addr, _s=sock) -> None:
            try:
                _s.sendto(data, addr)
            except OSError:
                pass  # unreachable peer: UDP is fire-and-forget

        vehicle.sendto = sendto
        with self.lock:
            self.vehicles.append(vehicle)
            self.sockets.append(sock)
            self.ports.append(bound)
        return bound

    def url(self, k: int) -> str:
        """pymavlink connection string a ground station uses to reach vehicle k."""
        return f"udpout:{self.host}:{self.ports[k]}"

    # ------------------------------------------------------------------ clock control
    def pause_at(self, sim_t: Optional[float]) -> None:
        """Stop advancing at simulated time ``sim_t`` (None: run freely)."""
        with self.lock:
            self._pause_at = sim_t
            if sim_t is None or self.sim_t + self.dt_s <= sim_t + 1e-9:
                self._paused.clear()

    def wait_paused(self, timeout: Optional[float] = None) -> bool:
        return self._paused.wait(timeout)

    def resume(self) -> None:
        self.pause_at(None)

    @property
    def achieved_speedup(self) -> float:
        """Simulated seconds per wall second while the clock was running (not frozen)."""
        wall = self._wall_run_s
        if self._run_since is not None:
            wall += time.monotonic() - self._run_since
        return self.sim_t / wall if wall > 0 else 0.0

    # ------------------------------------------------------------------ loop
    def start(self) -> "SimWorld":
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="sim-world", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        for s in self.sockets:
            try:
                s.close()
            except OSError:
                pass

    def __enter__(self) -> "SimWorld":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _service_sockets(self, timeout: float) -> None:
        try:
            ready, _, _ = select.select(self.sockets, [], [], timeout)
        except (OSError, ValueError):
            return
        now = time.monotonic()
        for sock in ready:
            k = self.sockets.index(sock)
            veh = self.vehicles[k]
            for _ in range(256):
                try:
                    data, addr = sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break
                with self.lock:
                    veh.handle_datagram(data, addr, now)

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:   # a simulator bug: keep it, do not vanish silently
            self.error = exc
            self._paused.set()
            raise

    def _loop(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            self._service_sockets(0.002)
            now = time.monotonic()
            elapsed = now - last
            last = now
            with self.lock:
                paused = (self._pause_at is not None
                          and self.sim_t + self.dt_s > self._pause_at + 1e-9)
                if paused:
                    self._paused.set()
                    if self._run_since is not None:   # running -> frozen
                        self._wall_run_s += now - self._run_since
                        self._run_since = None
                else:
                    if self._run_since is None:       # frozen -> running
                        self._run_since = now
                    # accumulate the wanted simulated time; whole physics steps consume it
                    self._target = max(self._target, self.sim_t) + elapsed * self.speedup
                    if self._pause_at is not None:
                        self._target = min(self._target, self._pause_at)
                    budget_end = now + 0.02   # keep servicing the sockets while behind
                    while self.sim_t + self.dt_s <= self._target + 1e-9:
                        self.steps += 1
                        self.sim_t = self.steps * self.dt_s
                        hit = False
                        for v in self.vehicles:
                            v.step(self.dt_s, self.sim_t)
                            hit = hit or v.break_hit
                        if hit:  # a harness breakpoint: freeze the clock right here
                            self._pause_at = self.sim_t
                            self._target = self.sim_t
                            self._paused.set()
                            break
                        if self.steps % 16 == 0 and time.monotonic() > budget_end:
                            self._target = self.sim_t  # CPU-bound: run slower, never skip
                            break
                for v in self.vehicles:
                    v.poll(self.sim_t, now)
