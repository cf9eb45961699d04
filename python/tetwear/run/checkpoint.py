"""Checkpoints: the engine's save_state() bytes plus the runner's own state, in one file written
atomically (temporary file, fsync, rename), so a crash leaves the previous checkpoint intact. Only
the latest checkpoint is kept.

Layout: b"TWCKPT01" | u64 len + runner state (JSON) | u64 len + engine state | sha256 of all before.
"""
from __future__ import annotations

import hashlib
import json
import struct
from pathlib import Path

from tetwear.errors import InputError, Raw
from tetwear.fsutil import atomic_write_bytes

MAGIC = b"TWCKPT01"
FILE_NAME = "checkpoint.twck"


def write_checkpoint(path, runner_state: dict, engine_state: bytes):
    meta = json.dumps(runner_state, sort_keys=True).encode()
    body = MAGIC + struct.pack("<Q", len(meta)) + meta + struct.pack("<Q", len(engine_state)) + bytes(engine_state)
    atomic_write_bytes(path, body + hashlib.sha256(body).digest())


def read_checkpoint(path) -> tuple[dict, bytes]:
    """(runner state, engine state); InputError naming the file when it is not a whole checkpoint."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, "file", "a checkpoint written by `tetwear run`", Raw("no such file")) from None

    def bad(why):
        return InputError(path, "file", "a complete tetwear checkpoint", Raw(why))

    if len(data) < len(MAGIC) + 16 + 32 or not data.startswith(MAGIC):
        raise bad("not a checkpoint file")
    body, digest = data[:-32], data[-32:]
    if hashlib.sha256(body).digest() != digest:
        raise bad("checksum mismatch (damaged file)")
    pos = len(MAGIC)
    (n_meta,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    meta = json.loads(body[pos:pos + n_meta])
    pos += n_meta
    (n_state,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    state = body[pos:pos + n_state]
    if pos + n_state != len(body):
        raise bad("inconsistent section lengths")
    return meta, state
