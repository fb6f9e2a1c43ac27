"""Is a Dask scheduler there? One bounded look at an address before a Dask client is made.

A Dask client's handshake has no timeout (distributed waits for the peer's first
message for ever), and it allocates whatever size the peer's first 8 bytes announce.
So a port that accepts TCP and never speaks (a silent service, an HTTP server waiting
for a request) hangs the client, and one that answers garbage makes it try to allocate
exabytes. This probe opens its own connection, with a deadline on every step and a
bound on the size it reads, and accepts the address only if the first message is a
Dask handshake (a small mapping with the peer's Python and pickle protocol).
"""

import socket
import ssl
import struct
import time

from pneubend_cli.core.errors import InputError

# The whole look at one address: connect, TLS, the first message.
PROBE_TIMEOUT_S = 10.0
# A scheduler's handshake is about 60 bytes; anything announcing more than this is not one.
MAX_HANDSHAKE_BYTES = 64 * 1024
_LENGTH = struct.Struct("<Q")  # Dask's length prefix, in the byte order of every platform Dask runs on


def probe_scheduler(
    address: str, host: str, port: int, tls: ssl.SSLContext | None, timeout_s: float = PROBE_TIMEOUT_S
) -> None:
    """Refuse `address` (InputError naming it) unless a Dask scheduler's handshake arrives there within `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    try:
        raw = socket.create_connection((host.strip("[]"), port), timeout=timeout_s)
    except OSError as exc:
        raise InputError(f"--scheduler {address}: cannot reach a Dask scheduler there ({exc})") from None
    with raw:
        try:
            stream = tls.wrap_socket(raw, server_hostname=None) if tls is not None else raw
            with stream:
                header = _read_exactly(stream, _LENGTH.size, deadline)
                (size,) = _LENGTH.unpack(header)
                if not 0 < size <= MAX_HANDSHAKE_BYTES:
                    raise InputError(
                        f"--scheduler {address}: the service there is not a Dask scheduler (its first message "
                        f"announces {size} bytes; a scheduler's handshake is under {MAX_HANDSHAKE_BYTES})"
                    )
                body = _read_exactly(stream, size, deadline)
        except TimeoutError:
            raise InputError(
                f"--scheduler {address}: the service there accepted the connection but sent no Dask handshake "
                f"within {timeout_s:g} s"
            ) from None
        except (OSError, ssl.SSLError) as exc:
            raise InputError(f"--scheduler {address}: the connection failed before a Dask handshake ({exc})") from None
    if not _is_handshake(body):
        raise InputError(f"--scheduler {address}: the service there is not a Dask scheduler (its first message is not "
                         "a Dask handshake)")  # fmt: skip


def _read_exactly(stream: socket.socket, size: int, deadline: float) -> bytes:
    """`size` bytes from `stream`, all before `deadline` (TimeoutError otherwise; OSError if it closes first)."""
    chunks, left = [], size
    while left:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError
        stream.settimeout(remaining)
        chunk = stream.recv(min(left, 65536))
        if not chunk:
            raise OSError("the peer closed the connection")
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _is_handshake(body: bytes) -> bool:
    """Whether `body` (a first message, already bounded in size) decodes as a Dask handshake: one msgpack frame."""
    import msgpack  # comes with the cluster extra; only --scheduler needs it
    from distributed.protocol.utils import unpack_frames

    try:
        frames, trailing = unpack_frames(body, partial=True)
        message = msgpack.unpackb(frames[0], use_list=False) if len(frames) == 1 and not trailing else None
    except Exception:  # whatever a garbled message makes the decoder raise, it is not a handshake
        return False
    return isinstance(message, dict) and "pickle-protocol" in message
