"""A minimal Betaflight blackbox encoder for synthetic logs and reader tests.

It writes what :func:`sysid.logs.read_blackbox` reads, in the format Betaflight records (one
``H`` header block, then frames): every main frame is an intra (``I``) frame, so no inter-frame
prediction is needed; slow (``S``) frames carry ``flightModeFlags``; an ``E`` LOG_END event
closes each log. Fields are signed variable-byte (zig-zag) integers with no predictor, except
``rcCommand[3]``, which is written as Betaflight writes it in I frames: unsigned, relative to
``minthrottle``. A throttle below ``minthrottle`` is therefore stored as the 32-bit two's
complement of a negative difference, which orangebox 0.4.0 decodes as ``2**32 + x`` -- the wrap
:func:`sysid.logs.read_blackbox` corrects. Any field set and header can be written, e.g. the
``debug[0..3]`` fields of a Betaflight 4.x log with its ``debug_mode``, ``motor_poles`` and
``Firmware revision`` headers (how the reader's RPM-debug tests build their logs).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["encode_blackbox"]

END_OF_LOG = b"E\xffEnd of log\x00"


def _uvb(v: int) -> bytes:
    """Unsigned variable-byte encoding of a 32-bit value."""
    v &= 0xFFFFFFFF
    out = bytearray()
    while v >= 0x80:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)
    return bytes(out)


def _svb(v: int) -> bytes:
    """Signed (zig-zag) variable-byte encoding."""
    v = int(v)
    return _uvb(((v << 1) ^ (v >> 31)) & 0xFFFFFFFF)


def encode_blackbox(main: Mapping[str, np.ndarray], slow: Mapping[str, np.ndarray] | None = None,
                    headers: Mapping[str, str] | None = None, minthrottle: int = 1070) -> bytes:
    """One blackbox log as bytes.

    Parameters
    ----------
    main : mapping of field name -> int array, shape (N,)
        Main-frame fields in order (two or more); must include ``loopIteration`` and ``time``
        [us].
    slow : mapping of field name -> int array, shape (N,), optional
        Slow-frame fields; a slow frame is written before main frame ``k`` whenever a value
        changes, and after frame 0 (the headers must be followed by an I frame, so frame 0
        decodes without slow fields). A lone field gets a zero ``stateFlags`` beside it.
    headers : mapping, optional
        Extra ``H name:value`` lines (e.g. ``motorOutput``, ``acc_1G``, ``Firmware revision``).
    minthrottle : int
        Predictor of ``rcCommand[3]`` (header ``minthrottle``).

    Returns
    -------
    bytes

    Examples
    --------
    >>> n = np.arange(3)
    >>> data = encode_blackbox({"loopIteration": n, "time": 1000 * n})
    >>> data[:10], data[-13:]
    (b'H Product:', b'E\\xffEnd of log\\x00')
    """
    names = list(main)
    cols = [np.asarray(main[k]).astype(np.int64) for k in names]
    n = cols[0].shape[0]
    thr = "rcCommand[3]"
    signed = ["0" if k in ("loopIteration", "time", thr) else "1" for k in names]
    predictor = ["4" if k == thr else "0" for k in names]
    encoding = ["1" if k == thr else "0" for k in names]
    lines = ["Product:Blackbox flight data recorder by Nicholas Sherlock", "Data version:2",
             f"Field I name:{','.join(names)}", f"Field I signed:{','.join(signed)}",
             f"Field I predictor:{','.join(predictor)}",
             f"Field I encoding:{','.join(encoding)}"]
    slow = dict(slow or {})
    if len(slow) == 1:  # orangebox 0.4.0 needs two or more fields per frame type
        slow["stateFlags"] = np.zeros_like(next(iter(slow.values())))
    slow_names = list(slow)
    scols = [np.asarray(slow[k]).astype(np.int64) for k in slow_names]
    if slow_names:
        zeros = ",".join("0" for _ in slow_names)
        ones = ",".join("1" for _ in slow_names)
        lines += [f"Field S name:{','.join(slow_names)}", f"Field S signed:{zeros}",
                  f"Field S predictor:{zeros}", f"Field S encoding:{ones}"]
    lines += ["I interval:1", "P interval:1/1", f"minthrottle:{minthrottle}"]
    lines += [f"{k}:{v}" for k, v in (headers or {}).items()]
    out = bytearray("".join(f"H {ln}\n" for ln in lines).encode())
    last_slow = None
    for k in range(n):
        now = tuple(int(c[k]) for c in scols)
        if scols and k > 0 and now != last_slow:
            out += b"S" + b"".join(_uvb(v) for v in now)
            last_slow = now
        out += b"I"
        for name, c in zip(names, cols):
            v = int(c[k])
            out += _uvb(v - minthrottle) if name == thr else _svb(v)
        if scols and k == 0:  # the headers must be followed by an I frame
            out += b"S" + b"".join(_uvb(v) for v in now)
            last_slow = now
    out += END_OF_LOG
    return bytes(out)
