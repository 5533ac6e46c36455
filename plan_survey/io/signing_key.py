"""Reading a MAVLink 2 signing key file safely, before anything is planned or written.

A key file holds exactly 32 raw bytes, or 64 hex digits (surrounding whitespace allowed).
At most :data:`MAX_KEY_FILE_BYTES` are read, whatever the file is (``/dev/zero`` ends at
that), and only a regular file is read: the file is opened with ``O_NONBLOCK`` and checked
with ``fstat`` first, so a FIFO, a device or a directory is refused without blocking.
"""
from __future__ import annotations

import os
import stat

from ..errors import InputError

FLAG = "--signing-key"
#: 64 hex digits with generous whitespace around them; a longer file is not a key
MAX_KEY_FILE_BYTES = 256


def read_signing_key(path) -> tuple[bytes, bool]:
    """(the 32-byte key, whether the file is readable by group or others).

    InputError naming ``--signing-key``, the file and the problem otherwise."""
    name = os.fspath(path)
    where = f"{FLAG} '{name}'"

    def bad(problem: str):
        raise InputError(where, problem)

    if not name:
        raise InputError(FLAG, "is empty")
    try:
        fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0)
                     | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        bad(f"cannot be read: {exc.strerror or exc}")
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            bad("is a directory, not a key file")
        if not stat.S_ISREG(st.st_mode):
            bad("is not a regular file (a device, FIFO or socket), not a key file")
        if st.st_size > MAX_KEY_FILE_BYTES:
            bad(f"is {st.st_size} bytes: a key file holds 32 bytes or 64 hex digits")
        chunks, size = [], 0
        while size <= MAX_KEY_FILE_BYTES:
            try:
                chunk = os.read(fd, MAX_KEY_FILE_BYTES + 1 - size)
            except OSError as exc:
                bad(f"cannot be read: {exc.strerror or exc}")
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        data = b"".join(chunks)
    finally:
        os.close(fd)
    shared = bool(st.st_mode & (stat.S_IRGRP | stat.S_IROTH))
    if len(data) > MAX_KEY_FILE_BYTES:
        bad(f"is more than {MAX_KEY_FILE_BYTES} bytes: a key file holds 32 bytes or 64 hex "
            f"digits")
    if len(data) == 32:
        return data, shared
    text = data.strip()
    if not data:
        bad("is empty: a key file holds 32 bytes or 64 hex digits")
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii")), shared
        except (ValueError, UnicodeDecodeError):
            bad("has 64 characters that are not all hex digits")
    bad(f"must be 32 bytes or 64 hex digits, got {len(data)} bytes")
    raise AssertionError  # unreachable


def shared_key_warning(path) -> str:
    return (f"plan-survey: warning: {FLAG} '{os.fspath(path)}' is readable by group or "
            f"others; anyone who reads it can command the vehicle (chmod 600 it)")
