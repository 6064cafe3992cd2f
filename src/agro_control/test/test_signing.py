"""The robot key and the signatures of /mode, commands and arm requests (core, no ROS)."""
import os
import stat

import pytest

from agro_common import signing
from agro_common.actuator_gate import ActuatorGate, GateConfig, Seal

KEY = bytes(range(32))
NOW_NS = 1_800_000_000_000_000_000


class Clock:
    def __init__(self, ns: int = NOW_NS) -> None:
        self.ns = ns

    def __call__(self) -> int:
        return self.ns


def test_key_init_is_32_random_bytes_only_the_owner_can_read(tmp_path):
    path = signing.write_key(str(tmp_path / 'cfg' / 'agro' / 'robot.key'))
    st = os.stat(path)
    assert stat.S_IMODE(st.st_mode) == 0o600 and st.st_size == 32
    assert stat.S_IMODE(os.stat(tmp_path / 'cfg' / 'agro').st_mode) == 0o700
    key = signing.load_key(path)
    with pytest.raises(signing.KeyFileError, match='--force'):
        signing.write_key(path)
    assert signing.load_key(path) == key, 'a refused init leaves the key alone'
    signing.write_key(path, force=True)
    assert signing.load_key(path) != key


@pytest.mark.parametrize('mode', [0o640, 0o604, 0o660, 0o644])
def test_a_key_group_or_others_can_read_is_refused(tmp_path, mode):
    path = signing.write_key(str(tmp_path / 'robot.key'))
    os.chmod(path, mode)
    with pytest.raises(signing.KeyFileError, match='chmod 600') as err:
        signing.load_key(path)
    assert '\n' not in str(err.value)


def test_missing_or_short_key_is_one_line_naming_agro_key_init(tmp_path):
    with pytest.raises(signing.KeyFileError, match='agro key init'):
        signing.load_key(str(tmp_path / 'none.key'))
    short = tmp_path / 'short.key'
    short.write_bytes(b'x' * 16)
    os.chmod(short, 0o600)
    with pytest.raises(signing.KeyFileError, match='16 bytes'):
        signing.load_key(str(short))


def test_default_key_path_is_outside_the_repository(monkeypatch, tmp_path):
    monkeypatch.delenv(signing.KEY_FILE_ENV, raising=False)
    monkeypatch.setenv('XDG_CONFIG_HOME', str(tmp_path))
    assert signing.default_key_path() == str(tmp_path / 'agro' / 'robot.key')
    monkeypatch.delenv('XDG_CONFIG_HOME')
    assert signing.default_key_path() == os.path.expanduser('~/.config/agro/robot.key')
    monkeypatch.setenv(signing.KEY_FILE_ENV, '/x/y.key')
    assert signing.default_key_path() == '/x/y.key'


def test_every_field_is_covered_and_streams_are_separate():
    base = dict(session=7, counter=9, stamp=(1, 2), mode=0, setpoint=[1.0, 2.0, 3.0, 4.0])
    ref = signing.wheel_bytes(**base)
    for field, other in (('session', 8), ('counter', 10), ('stamp', (1, 3)), ('mode', 1),
                         ('setpoint', [1.0, 2.0, 3.0, 4.5])):
        assert signing.wheel_bytes(**{**base, field: other}) != ref, field
    mode = dict(session=7, counter=9, stamp=(1, 2), state=0, armed=False, reason='x')
    ref = signing.mode_bytes(**mode)
    for field, other in (('state', 3), ('armed', True), ('reason', 'y'), ('session', 1)):
        assert signing.mode_bytes(**{**mode, field: other}) != ref, field
    # the same numbers as a steering command, an arm request: other bytes (stream tags)
    assert signing.steering_bytes(7, 9, (1, 2), [1.0, 2.0, 3.0, 4.0]) != \
        signing.wheel_bytes(**base)
    assert signing.arm_bytes(7, 9, True) != signing.arm_bytes(7, 9, False)


def sealed(signer, session=7, setpoint=(5.0, 5.0, 5.0, 5.0), stamp=(1, 2)):
    c = signer.counter(signing.WHEELS)
    data = signing.wheel_bytes(session, c, stamp, 0, setpoint)
    return c, data, signer.mac(data)


def test_verifier_refuses_unsigned_mis_signed_replayed_out_of_order_and_stale():
    clock = Clock()
    signer = signing.Signer(KEY, clock_ns=clock)
    v = signing.Verifier(KEY, clock_ns=clock)
    first = sealed(signer)
    clock.ns += 1000
    second = sealed(signer)
    assert v.check(signing.WHEELS, 7, *first) == ('', '')
    assert v.check(signing.WHEELS, 7, *first)[0] == signing.REPLAYED
    assert v.check(signing.WHEELS, 7, *second) == ('', '')
    assert v.check(signing.WHEELS, 7, *first)[0] == signing.REPLAYED, 'out of order'
    # unsigned: counter 0, zero MAC
    data = signing.wheel_bytes(7, 0, (1, 2), 0, [5.0] * 4)
    assert v.check(signing.WHEELS, 7, 0, data, signing.ZERO_MAC)[0] == signing.UNSIGNED
    # another key, or the content changed after signing
    c, data, _ = sealed(signer)
    wrong = signing.Signer(bytes(32), clock_ns=clock).mac(data)
    assert v.check(signing.WHEELS, 7, c, data, wrong)[0] == signing.BAD_MAC
    c, data, mac = sealed(signer)
    tampered = signing.wheel_bytes(7, c, (1, 2), 0, [9.0] * 4)
    assert v.check(signing.WHEELS, 7, c, tampered, mac)[0] == signing.BAD_MAC
    assert v.check(signing.WHEELS, 7, c + 1, data, mac)[0] == signing.BAD_MAC
    # a recording played to a verifier that never saw it: too old
    old = sealed(signer)
    clock.ns += int(2 * signing.MAX_AGE_S * 1e9)
    fresh = signing.Verifier(KEY, clock_ns=clock)
    kind, detail = fresh.check(signing.WHEELS, 7, *old)
    assert kind == signing.REPLAYED and 's ago' in detail
    assert fresh.check(signing.WHEELS, 7, *sealed(signer)) == ('', '')


def test_counters_rise_even_when_the_wall_clock_steps_back_and_per_session():
    clock = Clock()
    signer = signing.Signer(KEY, clock_ns=clock)
    a = signer.counter(signing.WHEELS)
    clock.ns -= 10_000_000_000
    assert signer.counter(signing.WHEELS) == a + 1
    v = signing.Verifier(KEY, clock_ns=Clock(NOW_NS))
    s1 = sealed(signer, session=1)
    s2 = sealed(signer, session=2)
    assert v.check(signing.WHEELS, 2, *s2) == ('', '')
    assert v.check(signing.WHEELS, 1, *s1) == ('', ''), 'each session has its own counter'


def _mode_seal(signer, session, armed):
    c = signer.counter(signing.MODE)
    data = signing.mode_bytes(session, c, (0, 0), 0, armed, 'r')
    return Seal(c, signer.mac(data), data)


def test_keyed_gate_takes_only_signed_mode_and_obeys_only_signed_commands():
    clock = Clock()
    signer = signing.Signer(KEY, clock_ns=clock)
    g = ActuatorGate(GateConfig(mode_timeout_s=0.25), signing.Verifier(KEY, clock_ns=clock))
    # a /mode that says armed with the live session, unsigned or forged: not taken at all
    assert g.on_mode(0.0, 0, True, 7) == signing.UNSIGNED
    forged = _mode_seal(signing.Signer(bytes(32), clock_ns=clock), 7, True)
    assert g.on_mode(0.0, 0, True, 7, forged) == signing.BAD_MAC
    assert not g.enabled(0.0) and g.why_disabled(0.0).startswith('no /mode received (2 ')
    real = _mode_seal(signer, 7, True)
    assert g.on_mode(0.0, 0, True, 7, real) == '' and g.enabled(0.0)
    assert g.on_mode(0.05, 0, True, 7, real) == signing.REPLAYED
    # commands of the right session: obeyed only when signed, once each
    assert g.check(0.1, 7)[0] == signing.UNSIGNED
    c, data, mac = sealed(signer)
    assert g.accept(0.1, 7, signing.WHEELS, Seal(c, mac, data))
    assert g.check(0.1, 7, signing.WHEELS, Seal(c, mac, data))[0] == signing.REPLAYED
    c, data, mac = sealed(signer)
    assert g.check(0.1, 7, signing.STEERING, Seal(c, mac, data))[0] == signing.BAD_MAC, \
        'a wheel MAC is no steering MAC'
    assert g.refused == 3
    # a signed disarm closes it; a replayed armed /mode does not reopen it
    disarm = _mode_seal(signer, 7, False)
    assert g.on_mode(0.2, 0, False, 7, disarm) == '' and not g.enabled(0.2)
    assert g.on_mode(0.21, 0, True, 7, real) == signing.REPLAYED and not g.enabled(0.21)


def test_unkeyed_gate_ignores_signatures():
    g = ActuatorGate(GateConfig(mode_timeout_s=0.25))
    assert g.on_mode(0.0, 0, True, 7) == '' and g.accept(0.0, 7)
