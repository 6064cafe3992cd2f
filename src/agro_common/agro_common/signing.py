"""Signed commands: the robot's secret key, the bytes a MAC covers, signer and verifier.

No ROS imports. What MAVLink 2 message signing does for PX4 and ArduPilot links, for the
topics that move the robot (the PyPI Fast DDS is built without DDS security, so SROS2 is not
available here):

- one secret key per robot, 32 random bytes in a file of mode 0600 outside the repository
  (:func:`write_key`, ``agro key init``; :func:`load_key` refuses a file group or others
  can read);
- every ``/mode``, ``wheels/command`` and ``steering/command`` and every signed arm request
  carries ``counter`` (uint64) and ``mac`` (uint8[32]): HMAC-SHA256 under the key of
  canonical bytes (:func:`mode_bytes`, :func:`wheel_bytes`, :func:`steering_bytes`,
  :func:`arm_bytes`: a stream tag, then the fields struct-packed little-endian, never CDR)
  that include the message's content, its ``session`` and the counter;
- the counter is the signer's wall clock in nanoseconds, forced to increase by at least 1
  per message (:class:`Signer`), so it survives a restart of the signer and tells a
  verifier that just started how old a message is;
- a verifier (:class:`Verifier`) refuses a message that is unsigned, mis-signed, older than
  ``max_age_s`` on its own wall clock, or whose counter is not above the last one it
  accepted on that stream and session (a replay, or out of order).

What this does not do: hide anything (every message is readable on the domain), or stop
anyone who can read the key file (local root). docs/SAFETY.md, "Threat model".
"""
from __future__ import annotations

import collections
import dataclasses
import hashlib
import hmac
import os
import stat
import struct
import time
from typing import Callable, Optional, Sequence

from agro_common.param_spec import Param

KEY_BYTES = 32
"""Length of the secret key [bytes]."""

MAC_BYTES = 32
"""Length of an HMAC-SHA256 [bytes] (the ``mac`` fields are ``uint8[32]``)."""

KEY_FILE_ENV = 'AGRO_KEY_FILE'
"""Environment variable naming the key file (else :func:`default_key_path`)."""

MAX_AGE_S = 1.0
"""A signed message older than this on the verifier's wall clock is refused [s]: commands
are answered within milliseconds, ``/mode`` is republished at 20 Hz; a message this old is
a replay, or so late that acting on it would be wrong anyway."""

SESSIONS_KEPT = 8
"""Sessions per stream a verifier remembers the last counter of."""

# stream tags: what a MAC is for, so a MAC of one kind is never valid as another
MODE = b'agro/mode/1'
WHEELS = b'agro/wheels/command/1'
STEERING = b'agro/steering/command/1'
ARM = b'agro/arm_signed/1'

KEY_FILE_PARAM = Param('', "the robot's secret key (made by agro key init, mode 0600): sign "
                       "or verify /mode, the actuator commands and arm requests; '' = none, "
                       'nothing signed or verified (the simulator). The robot launch sets it')
"""The ``key_file`` parameter of every node that signs or verifies."""

ZERO_MAC = bytes(MAC_BYTES)
"""The ``mac`` of an unsigned message (the fields' default)."""

UNSIGNED = 'unsigned'
BAD_MAC = 'bad signature'
REPLAYED = 'replayed'
"""Refusal kinds of :meth:`Verifier.check` (also the keys of the drivers' refusal counts)."""


class KeyFileError(ValueError):
    """A key file that cannot be used; the message is one line naming the file and the fix."""


def default_key_path() -> str:
    """Return the key file: ``$AGRO_KEY_FILE``, else ``$XDG_CONFIG_HOME/agro/robot.key``.

    (``~/.config/agro/robot.key`` without ``XDG_CONFIG_HOME``): outside any checkout.
    """
    given = os.environ.get(KEY_FILE_ENV, '')
    if given:
        return os.path.expanduser(given)
    config = os.environ.get('XDG_CONFIG_HOME') or os.path.join(os.path.expanduser('~'),
                                                                '.config')
    return os.path.join(config, 'agro', 'robot.key')


def write_key(path: str, *, force: bool = False) -> str:
    """Write a new key of :data:`KEY_BYTES` random bytes to ``path``, mode 0600.

    Refuses (:class:`KeyFileError`) an existing file unless ``force``. The parent directory is
    made (mode 0700) if missing. Returns the absolute path.
    """
    path = os.path.abspath(os.path.expanduser(path))
    if os.path.lexists(path) and not force:
        raise KeyFileError(f'{path} exists: keep it (every node of the robot uses it) or '
                        'replace it with --force')
    os.makedirs(os.path.dirname(path), mode=0o700, exist_ok=True)
    tmp = f'{path}.new.{os.getpid()}'
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, os.urandom(KEY_BYTES))
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    return path


def load_key(path: str) -> bytes:
    """Return the key in ``path``.

    Refuses (:class:`KeyFileError`, one line) a missing file, one that group or others may read
    or write, one that is not a regular file, and one of the wrong length.
    """
    path = os.path.expanduser(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NOFOLLOW', 0))
    except FileNotFoundError:
        raise KeyFileError(f'no robot key at {path}: make one with `agro key init`') from None
    except OSError as exc:
        raise KeyFileError(f'robot key {path}: {exc.strerror}') from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f'robot key {path} is not a regular file')
        if st.st_mode & 0o077:
            raise KeyFileError(f'robot key {path} has mode {stat.S_IMODE(st.st_mode):04o}: '
                            f'group or others can read it; chmod 600 {path} (or make a new '
                            'one with `agro key init --force`)')
        data = os.read(fd, KEY_BYTES + 1)
    finally:
        os.close(fd)
    if len(data) != KEY_BYTES:
        raise KeyFileError(f'robot key {path} holds {len(data)} bytes, not {KEY_BYTES}: make '
                        'a new one with `agro key init --force`')
    return data


# ------------------------------------------------------------------ canonical bytes
_HEAD = struct.Struct('<IQ')        # session, counter
_STAMP = struct.Struct('<iI')       # header.stamp sec, nanosec
_WHEEL = struct.Struct('<iIB4d')    # stamp, mode, setpoint[4]
_STEER = struct.Struct('<iI4d')     # stamp, angle[4]
_MODE = struct.Struct('<iIB?')      # stamp, state, armed
_ARM = struct.Struct('<?')          # arm (true) or disarm


def _head(tag: bytes, session: int, counter: int) -> bytes:
    return tag + b'\0' + _HEAD.pack(int(session), int(counter))


def mode_bytes(session: int, counter: int, stamp: tuple[int, int], state: int, armed: bool,
               reason: str) -> bytes:
    """Return what the MAC of a ``/mode`` covers.

    Session, counter, stamp, state, armed and reason.
    """
    text = reason.encode('utf-8')
    return _head(MODE, session, counter) + _MODE.pack(int(stamp[0]), int(stamp[1]),
                                                      int(state), bool(armed)) + \
        struct.pack('<I', len(text)) + text


def wheel_bytes(session: int, counter: int, stamp: tuple[int, int], mode: int,
                setpoint: Sequence[float]) -> bytes:
    """Return what the MAC of a ``wheels/command`` covers.

    Session, counter, stamp, mode and setpoint.
    """
    return _head(WHEELS, session, counter) + _WHEEL.pack(int(stamp[0]), int(stamp[1]),
                                                         int(mode), *setpoint)


def steering_bytes(session: int, counter: int, stamp: tuple[int, int],
                   angle: Sequence[float]) -> bytes:
    """Return what the MAC of a ``steering/command`` covers: session, counter, stamp, angle."""
    return _head(STEERING, session, counter) + _STEER.pack(int(stamp[0]), int(stamp[1]),
                                                           *angle)


def arm_bytes(session: int, counter: int, arm: bool) -> bytes:
    """Return what the MAC of a signed arm request covers: session, counter, arm or disarm."""
    return _head(ARM, session, counter) + _ARM.pack(bool(arm))


def mac_of(key: bytes, data: bytes) -> bytes:
    """Return the HMAC-SHA256 of ``data`` under ``key``."""
    return hmac.new(key, data, hashlib.sha256).digest()


class _Mac:
    """HMAC-SHA256 under one key, the keyed state computed once (copied per message)."""

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_BYTES:
            raise ValueError(f'a key has {KEY_BYTES} bytes, got {len(key)}')
        self._base = hmac.new(key, digestmod=hashlib.sha256)

    def __call__(self, data: bytes) -> bytes:
        h = self._base.copy()
        h.update(data)
        return h.digest()


# ------------------------------------------------------------------ signer and verifier
class Signer:
    """Makes counters and MACs for one signing node.

    :param clock_ns: wall clock [ns] (``time.time_ns``; a test may pass its own).
    """

    def __init__(self, key: bytes, clock_ns: Callable[[], int] = time.time_ns) -> None:
        self._mac = _Mac(key)
        self._clock_ns = clock_ns
        self._last: dict[bytes, int] = {}

    def counter(self, stream: bytes) -> int:
        """Return the next counter of ``stream``: the wall clock [ns], above the last one."""
        c = max(self._clock_ns(), self._last.get(stream, 0) + 1)
        self._last[stream] = c
        return c

    def mac(self, data: bytes) -> bytes:
        """Return the MAC of canonical bytes."""
        return self._mac(data)


@dataclasses.dataclass
class _Stream:
    last: collections.OrderedDict = dataclasses.field(
        default_factory=collections.OrderedDict)   # session -> last counter accepted


class Verifier:
    """Checks MACs and refuses replays, for one receiving node.

    :param max_age_s: a message whose counter is older than this on ``clock_ns`` is refused
        (a verifier that just started refuses old recordings this way) [s].
    """

    def __init__(self, key: bytes, *, max_age_s: float = MAX_AGE_S,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        self._mac = _Mac(key)
        self._max_age_ns = int(max_age_s * 1e9)
        self._clock_ns = clock_ns
        self._streams: dict[bytes, _Stream] = {}

    def check(self, stream: bytes, session: int, counter: int, data: bytes,
              mac: bytes) -> tuple[str, str]:
        """Return ``('', '')`` for a good message (and remember its counter), else the refusal.

        ``(kind, detail)`` with kind :data:`UNSIGNED`, :data:`BAD_MAC` or :data:`REPLAYED`.
        ``data`` are the canonical bytes the signer made (built with ``counter``).
        """
        if counter == 0 and mac == ZERO_MAC:
            return UNSIGNED, 'no signature'
        at = len(stream) + 1
        if data[:at] != stream + b'\0' or len(data) < at + _HEAD.size or \
                _HEAD.unpack_from(data, at) != (session, counter):
            return BAD_MAC, 'session or counter not those the signed bytes hold'
        if len(mac) != MAC_BYTES or not hmac.compare_digest(mac, self._mac(data)):
            return BAD_MAC, "MAC does not match (not signed with this robot's key)"
        s = self._streams.setdefault(stream, _Stream())
        last = s.last.get(session)
        if last is not None and counter <= last:
            return REPLAYED, f'counter {counter} not above {last}'
        age_ns = self._clock_ns() - counter
        if age_ns > self._max_age_ns:
            return REPLAYED, f'signed {age_ns * 1e-9:.3f} s ago'
        s.last[session] = counter
        s.last.move_to_end(session)
        while len(s.last) > SESSIONS_KEPT:
            s.last.popitem(last=False)
        return '', ''


def sign_arm(signer: Signer, session: int, arm: bool) -> tuple[int, bytes]:
    """Return ``(counter, mac)`` of a signed arm (or disarm) request for ``session``."""
    counter = signer.counter(ARM)
    return counter, signer.mac(arm_bytes(session, counter, arm))


def key_from_parameter(path: str) -> Optional[bytes]:
    """Return the key of a node's ``key_file`` parameter ('' = no key: None).

    Raises :class:`KeyFileError` (one line) when a path is given but unusable.
    """
    return load_key(path) if path else None
