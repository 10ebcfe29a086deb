"""``--address HOST:PORT``: parse it and check that a Ray cluster answers there, before anything starts.

``ray.init(address=...)`` on an address where nothing listens keeps retrying for a long
time and then fails with a message that names neither the option nor the address. So the
command checks first: the text must be ``HOST:PORT`` (the head node's GCS address, what
``ray start --head`` prints), and a TCP connection to it must open within a few seconds;
otherwise a :class:`ClusterAddressError` (a ``ValueError``, so ``iamarl`` prints it as a
one-line error with exit code 2) names the address and what was wrong. Written with the
standard library's ``socket`` because the check is one connection attempt.
"""

from __future__ import annotations

import socket
from typing import Any

CONNECT_TIMEOUT_S = 5.0


class ClusterAddressError(ValueError):
    """``--address`` is malformed, or no Ray cluster answers there."""


class RayMissingError(RuntimeError):
    """The Ray backend was asked for but Ray is not installed."""


def parse_address(text: str) -> tuple[str, int]:
    """``(host, port)`` of ``HOST:PORT``; a :class:`ClusterAddressError` naming the allowed form otherwise."""
    host, sep, port_text = text.strip().rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise ClusterAddressError(f"--address {text!r}: expected HOST:PORT with a port in 1..65535 "
                                  "(the head node's address that `ray start --head` prints, e.g. 127.0.0.1:6379)")
    return host, int(port_text)


def check_reachable(text: str, timeout: float = CONNECT_TIMEOUT_S) -> tuple[str, int]:
    """Parse ``text`` and open (and close) one TCP connection to it; a :class:`ClusterAddressError` if none opens."""
    host, port = parse_address(text)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as error:
        reason = "timed out" if isinstance(error, TimeoutError) else (error.strerror or str(error))
        raise ClusterAddressError(f"--address {text!r}: no Ray cluster answers there ({reason} within "
                                  f"{timeout:.0f} s); start one with `ray start --head` or fix the address") from None
    return host, port


def import_ray() -> Any:
    """The ``ray`` module, or a :class:`RayMissingError` saying how to install the extra."""
    try:
        import ray
    except ImportError:
        raise RayMissingError('the Ray backend needs Ray: pip install -e ".[ray]"') from None
    return ray


def connect(address: str | None, **init_kwargs: Any) -> Any:
    """Connect to the cluster at ``address`` (checked first), or start a local Ray instance when it is None.

    A connection that already exists is reused. A local instance starts without Ray's dashboard
    (nothing here reads it; a cluster's head decides for itself). Returns the ``ray`` module."""
    if address is not None:  # a bad address is named before Ray is even imported
        check_reachable(address)
    ray = import_ray()
    if address is None:
        init_kwargs.setdefault("include_dashboard", False)
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=True, configure_logging=False, **init_kwargs)
    return ray
