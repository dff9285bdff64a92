"""Checkpoints of a run: the FMU states, the step index and the rows so far, in one ``.npz`` file.

Written atomically (a temporary file, then a rename). A checkpoint resumes only its own run: its header
binds it to the system, the content (SHA-256) of every FMU, every parameter value, the connections, the
coupling, the step, the start time and what is recorded, and anything else is refused with what differs.
Its content (header, rows, every state) is signed with HMAC-SHA-256 under a per-user key
(``~/.cache/fdsc/checkpoint.key``, 0600 in a 0700 folder): a checkpoint edited and its checksum recomputed
is refused, as is one of another user. The master checks too that the rows are the ones the run records up
to the checkpoint (their count and their time stamps) and that the stop time is not before it.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SystemDefinitionError
from .instance import FmuInstance
from .paths import private_folder_problem, user_cache_dir

KEY_NAME = "checkpoint.key"
MAX_CHECKPOINT_BYTES = 1 << 30
"""Largest checkpoint file read [bytes]."""


def _key() -> bytes:
    """The per-user signing key, created (32 random bytes, 0600) on first use."""
    folder = user_cache_dir()
    problem = private_folder_problem(folder)
    if problem:
        raise SystemDefinitionError(f"refusing the checkpoint key folder {folder}: {problem}")
    path = folder / KEY_NAME
    try:
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        pass
    else:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(secrets.token_bytes(32))
    key = path.read_bytes()
    if len(key) != 32:
        raise SystemDefinitionError(f"the checkpoint key {path} is not 32 bytes; remove it to make a new one")
    return key


def _signature(key: bytes, header: bytes, rows: np.ndarray, states: Mapping[str, bytes]) -> str:
    mac = hmac.new(key, digestmod=hashlib.sha256)
    mac.update(len(header).to_bytes(8, "little") + header)
    mac.update(repr((rows.dtype.str, rows.shape)).encode())
    mac.update(np.ascontiguousarray(rows).tobytes())
    for name in sorted(states):
        mac.update(name.encode() + b"\0" + len(states[name]).to_bytes(8, "little") + states[name])
    return mac.hexdigest()


def file_digest(path: Path | str) -> str:
    """SHA-256 of a file (an FMU's content, to bind a checkpoint to it)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def write_checkpoint(
    path: Path, instances: Mapping[str, FmuInstance], header: Mapping[str, Any], rows: np.ndarray, t: float
) -> None:
    """Save every instance's serialized state (at time ``t`` [s]), ``header`` and ``rows`` to ``path``."""
    states = {name: instance.save_state(t) for name, instance in instances.items()}
    content = {**header, "instances": list(states)}
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp.npz")
    arrays: dict[str, Any] = {
        f"state_{name}": np.frombuffer(blob, dtype=np.uint8) for name, blob in states.items()
    }
    rows = np.ascontiguousarray(rows, dtype=float)
    encoded = json.dumps(content).encode()
    arrays["rows"] = rows
    arrays["header"] = np.frombuffer(encoded, dtype=np.uint8)
    arrays["signature"] = np.frombuffer(_signature(_key(), encoded, rows, states).encode(), dtype=np.uint8)
    np.savez(temporary, **arrays)
    temporary.replace(path)


def read_checkpoint(
    path: Path, expected: Mapping[str, Any]
) -> tuple[dict[str, Any], np.ndarray, dict[str, bytes]]:
    """(header, rows, states by instance) of a checkpoint, after checking its signature and the
    ``expected`` header entries."""
    if not path.exists():
        raise SystemDefinitionError(f"checkpoint {path} does not exist")
    if not path.is_file():
        raise SystemDefinitionError(f"checkpoint {path} is not a regular file")
    size = path.stat().st_size
    if size > MAX_CHECKPOINT_BYTES:
        raise SystemDefinitionError(
            f"checkpoint {path} is {size} bytes, more than the limit of {MAX_CHECKPOINT_BYTES}"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            encoded = bytes(data["header"])
            header = json.loads(encoded.decode())
            rows = np.array(data["rows"])
            states = {name: bytes(data[f"state_{name}"]) for name in header["instances"]}
            signature = bytes(data["signature"]).decode() if "signature" in data.files else ""
    except (OSError, ValueError, KeyError, TypeError, EOFError) as exc:
        raise SystemDefinitionError(f"checkpoint {path} is not readable: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - zlib/zipfile errors of a damaged file
        raise SystemDefinitionError(f"checkpoint {path} is not readable: {exc}") from None
    if not isinstance(header, dict) or rows.dtype != np.float64 or rows.ndim != 2:
        raise SystemDefinitionError(
            f"checkpoint {path} is not readable: a header object and 2-D float rows expected"
        )
    if not hmac.compare_digest(signature, _signature(_key(), encoded, rows, states)):
        raise SystemDefinitionError(
            f"checkpoint {path} is refused: its signature does not match its content (edited, damaged, or "
            "written by another user)"
        )
    for key, mine in expected.items():
        theirs = header.get(key)
        if theirs != mine:
            if isinstance(theirs, dict) and isinstance(mine, dict):
                differ = sorted(k for k in set(theirs) | set(mine) if theirs.get(k) != mine.get(k))
                first = differ[0]
                raise SystemDefinitionError(
                    f"checkpoint {path} does not match this run: its {key} differ ({len(differ)}): {first} is "
                    f"{theirs.get(first)!r} in the checkpoint, {mine.get(first)!r} in this run"
                )
            raise SystemDefinitionError(
                f"checkpoint {path} does not match this run: its {key} is {theirs!r}, the run's is {mine!r}"
            )
    return header, rows, states
