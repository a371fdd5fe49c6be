"""Who may couple: the per-run token, the endpoint's reach, the bounds of the timeouts.

The C++ twin is ``coupling/cpp/include/bgkcoupling/access.hpp``; the rules are
PROTOCOL.md section 5 (token) and section 1 (endpoints).

Examples
--------
>>> exposure("tcp://127.0.0.1:5600") is None, exposure("ipc:///tmp/run/ch0") is None
(True, True)
>>> exposure("tcp://*:5600")
"host '*' is every network interface"
>>> same_token("a" * 32, "a" * 32), same_token("a" * 32, "b" * 32)
(True, False)
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import os
from typing import Mapping

__all__ = [
    "TOKEN_VARIABLE",
    "MIN_TOKEN_LENGTH",
    "MAX_TOKEN_LENGTH",
    "MIN_TIMEOUT",
    "MAX_TIMEOUT",
    "check_token",
    "token_from_environment",
    "same_token",
    "exposure",
    "check_timeout",
]

TOKEN_VARIABLE = "BGK_COUPLING_TOKEN"
"""Environment variable that carries the run's token to both codes (never a command-line argument:
``ps`` shows those to every user, a process's environment only to its owner)."""

MIN_TOKEN_LENGTH = 32
"""Shortest token accepted: 32 hex digits are 128 bits."""

MAX_TOKEN_LENGTH = 1024
"""Longest token accepted."""

MIN_TIMEOUT = 0.1
"""Shortest timeout [s] the codes accept (as ``coupled.toml``'s ``coupling.timeout``)."""

MAX_TIMEOUT = 86400.0
"""Longest timeout [s] the codes accept: one day (as ``coupling.timeout``)."""


def check_token(token: str, where: str = TOKEN_VARIABLE) -> str:
    """``token`` if it is 32 to 1024 printable ASCII characters without spaces, else `ValueError`.

    The message names ``where``, the length and the first bad character's position, never the token.
    """
    if not MIN_TOKEN_LENGTH <= len(token) <= MAX_TOKEN_LENGTH:
        raise ValueError(f"{where}: {len(token)} characters: expected {MIN_TOKEN_LENGTH} to {MAX_TOKEN_LENGTH} "
                         "printable ASCII characters without spaces (e.g. 64 hex digits from "
                         "python3 -c 'import secrets; print(secrets.token_hex(32))')")
    for i, c in enumerate(token):
        if not "!" <= c <= "~":
            raise ValueError(f"{where}: character {i + 1} of {len(token)} is not printable ASCII or is a space: "
                             "expected printable ASCII characters without spaces")
    return token


def token_from_environment(environ: Mapping[str, str] | None = None) -> str | None:
    """The run's token from ``BGK_COUPLING_TOKEN`` (None: not set), checked by `check_token`.

    Raises
    ------
    ValueError
        The variable is set but empty or not a valid token.
    """
    value = (os.environ if environ is None else environ).get(TOKEN_VARIABLE)
    if value is None:
        return None
    return check_token(value)


def same_token(given: str, expected: str) -> bool:
    """Whether two tokens are equal, in a time that does not depend on where they differ.

    Both are hashed first, so that the comparison does not depend on their lengths either.
    """
    return hmac.compare_digest(hashlib.sha256(given.encode()).digest(), hashlib.sha256(expected.encode()).digest())


_WILDCARDS = ("*", "0.0.0.0", "::", "[::]")


def _host_exposure(host: str) -> str | None:
    if host in _WILDCARDS:
        return f"host {host!r} is every network interface"
    if host == "localhost":
        return None
    try:
        if ipaddress.ip_address(host.strip("[]")).is_loopback:
            return None
        return f"host {host!r} is not a loopback address"
    except ValueError:
        return f"host {host!r} is a name or an interface, not a loopback address"


def exposure(endpoint: str) -> str | None:
    """Why ``endpoint`` reaches beyond this machine, or None (a loopback tcp host, ``ipc://``, ``inproc://``).

    Loopback hosts are 127.0.0.0/8, ``::1`` and ``localhost``; a wildcard (``*``, ``0.0.0.0``, ``::``), any
    other address, a host name or an interface name reaches other machines, and so does every other
    ZeroMQ transport.

    Examples
    --------
    >>> exposure("tcp://[::1]:5600") is None
    True
    >>> exposure("tcp://192.0.2.7:5600")
    "host '192.0.2.7' is not a loopback address"
    """
    if endpoint.startswith(("ipc://", "inproc://")):
        return None
    if not endpoint.startswith("tcp://"):
        scheme = endpoint.split("://", 1)[0] if "://" in endpoint else endpoint
        return f"transport {scheme!r} is not a local one (tcp on a loopback host, ipc, inproc)"
    for part in endpoint[len("tcp://"):].split(";"):  # connect: "source;destination"
        host = part.rsplit(":", 1)[0] if ":" in part and not part.endswith("]") else part
        problem = _host_exposure(host)
        if problem is not None:
            return problem
    return None


def check_timeout(value: float, where: str) -> float:
    """``value`` if it is a number of seconds in [0.1, 86400], else `ValueError` naming ``where``."""
    if not (MIN_TIMEOUT <= value <= MAX_TIMEOUT):  # also refuses nan
        raise ValueError(f"{where} = {value!r}: expected a number of seconds in [{MIN_TIMEOUT:g}, {MAX_TIMEOUT:g}]")
    return float(value)
