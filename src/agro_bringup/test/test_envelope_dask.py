"""``agro envelope --dask``: a real scheduler, two real workers, one of them killed midway.

The scheduler and workers are the ``dask`` command of the project's environment (its
``bin``), on 127.0.0.1 only, on free ports; each in a process group of its own, ended with
its group in the teardown. The sweep runs through ``agro envelope`` (a process of its own),
one worker is killed once the first chunks are done, and the cells are those of the same
sweep run here, locally: the scheduler gives the lost worker's chunks to the other one.
"""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from agro_bringup import envelope as env

pytest.importorskip('distributed')
SWEEP = ['monte-carlo', '--samples', '16', '--chunk-size', '2', '--laws', 'pd', '--seed', '5',
         '--json']
DASK = os.path.join(os.path.dirname(sys.executable), 'dask')


def _start(args, log):
    return subprocess.Popen([DASK, *args], stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)


def _end(proc):
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(timeout=10)


def _wait_for(pred, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.1)
    raise AssertionError(f'timed out waiting for {what}')


@pytest.fixture
def cluster(tmp_path):
    """Start a scheduler and two single-threaded workers without nannies (a kill is final)."""
    if not os.access(DASK, os.X_OK):
        pytest.skip(f'no dask command at {DASK}')
    info = tmp_path / 'scheduler.json'
    log = open(tmp_path / 'dask.log', 'wb')
    procs = [_start(['scheduler', '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
                     '--scheduler-file', str(info)], log)]
    try:
        _wait_for(lambda: info.exists() and info.stat().st_size > 0, 60, 'the scheduler')
        address = json.loads(info.read_text())['address']
        assert address.startswith('tcp://127.0.0.1:')
        for k in range(2):
            procs.append(_start(['worker', address, '--host', '127.0.0.1', '--nthreads', '1',
                                 '--no-nanny', '--no-dashboard', '--name', f'w{k}'], log))
        from distributed import Client
        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        yield address, procs
    finally:
        for p in reversed(procs):
            _end(p)
        log.close()


def test_a_sweep_on_a_real_cluster_survives_a_lost_worker(cluster, tmp_path, capsys):
    address, procs = cluster
    cache = tmp_path / 'cache'
    sweep = subprocess.Popen([sys.executable, '-m', 'agro_bringup.envelope', *SWEEP,
                              '--dask', address, '--cache', str(cache)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             start_new_session=True)
    try:
        chunks = 8

        def done():
            return len(list(cache.glob('*.json'))) if cache.exists() else 0
        _wait_for(lambda: done() >= 1 or sweep.poll() is not None, 240, 'a first chunk')
        victim = procs[1]
        os.killpg(victim.pid, signal.SIGKILL)      # a worker lost midway
        victim.wait(timeout=10)
        finished_at_kill = done()
        out, err = sweep.communicate(timeout=300)
    finally:
        _end(sweep)
    assert sweep.returncode == 0, err.decode()
    assert finished_at_kill < chunks, 'the worker was killed with chunks still to run'
    remote = json.loads(out)['cells']
    assert env.main([*SWEEP, '--workers', '1', '--cache', '']) == 0
    local = json.loads(capsys.readouterr().out)['cells']
    assert len(remote) == 16 and remote == local
