"""Dask scheduler addresses: parsed strictly, and probed with a bounded handshake before a
client is made.

A client connecting to something that is not a Dask scheduler can wait forever (a listener
that never answers), try to allocate what a garbage frame claims (exbibytes), or leave a
half-made client whose clean-up prints a traceback ten seconds later. The probe speaks the
first message of the protocol itself, under one deadline, and turns every failure into one
:class:`~sysid.errors.InputError` line.
"""

from __future__ import annotations

import asyncio
from urllib.parse import urlsplit

from sysid.errors import InputError

__all__ = ["SCHEMES", "parse_address", "probe"]

#: transports a scheduler address may name
SCHEMES = ("tcp", "tls")


def parse_address(text: str) -> str:
    """``text`` as ``SCHEME://HOST:PORT`` if it is one (port 1-65535), else InputError."""
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"scheduler address {text!r} is invalid: give tcp://HOST:PORT")
    parts = urlsplit(text.strip())
    bad = None
    try:
        port = parts.port
    except ValueError:                         # not a number, or out of 0-65535
        port, bad = None, "the port must be a number in 1-65535"
    if parts.scheme not in SCHEMES:
        bad = f"the scheme must be {' or '.join(s + '://' for s in SCHEMES)}"
    elif not parts.hostname:
        bad = "the host is missing"
    elif bad is None and not port:
        bad = "the port is missing" if port is None else "the port must be in 1-65535"
    elif parts.path not in ("", "/") or parts.query or parts.fragment:
        bad = "only SCHEME://HOST:PORT is allowed"
    if bad:
        raise InputError(f"scheduler address {text!r} is invalid: {bad}")
    return f"{parts.scheme}://{parts.netloc}"


async def _identity(address: str, timeout: float) -> dict:
    from distributed.comm import connect

    comm = await connect(address, timeout=timeout)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def probe(address: str, timeout: float) -> None:
    """Check that a Dask scheduler answers at ``address`` within ``timeout`` [s].

    Raises
    ------
    InputError
        Nothing answers, something answers that is not a Dask scheduler, or it does not
        answer in time.
    """
    async def bounded():
        return await asyncio.wait_for(_identity(address, timeout), timeout)

    try:
        reply = asyncio.run(bounded())
    except (asyncio.TimeoutError, TimeoutError):
        raise InputError(f"no Dask scheduler answered at {address} within {timeout:g} s "
                         "(start one with `dask scheduler`)") from None
    except OSError:
        raise InputError(f"no Dask scheduler answered at {address} within {timeout:g} s "
                         "(start one with `dask scheduler`)") from None
    except (MemoryError, AssertionError, ValueError, TypeError, KeyError, EOFError) as exc:
        # a garbage frame: a length no one can allocate, a bad header, undecodable bytes
        raise InputError(f"{address} does not speak the Dask protocol "
                         f"({type(exc).__name__})") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        raise InputError(f"{address} is not a Dask scheduler (it answered as {kind!r})")
