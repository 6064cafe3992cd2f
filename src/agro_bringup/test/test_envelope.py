"""``agro envelope``: the sweeps' documents, verdicts, resumable cache and the Dask path."""
import json

import pytest

from agro_bringup import envelope as env
from agro_bringup.envelope import runner, sweeps
from agro_bringup.param_files import robot_params

ROBOT = robot_params()


def test_ranges_and_refusals():
    assert env.parse_range('0.5:2.0:4', 'height', 0.2, 10) == [0.5, 1.0, 1.5, 2.0]
    assert env.parse_range('16,-23', 'roll', -90, 90) == [16.0, -23.0]
    for text, words in (('1e308', 'outside'), ('a:b:c', 'not START'), ('0:1:0', 'COUNT'),
                        ('nan', 'outside')):
        with pytest.raises(env.EnvelopeError, match=words):
            env.parse_range(text, 'height', 0.2, 10)


def test_wilson_interval_and_spearman():
    lo, hi = env.wilson_interval(90, 100)
    assert 0.82 < lo < 0.84 and 0.94 < hi < 0.96
    assert env.wilson_interval(0, 10)[0] == 0.0
    assert env.spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert env.spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)


def test_safe_speed_ranges():
    cells = [{'law': 'pd', 'ledge_height_m': 1.2, 'forward_speed_m_s': v, 'success': ok}
             for v, ok in ((0.5, False), (1.0, True), (1.5, True), (2.0, False), (2.5, True))]
    out = env.safe_speeds(cells)['pd']['1.2']
    assert out['safe_speeds_m_s'] == [1.0, 1.5, 2.5]
    assert out['safe_range_m_s'] == [1.0, 1.5]


@pytest.fixture(scope='module')
def small_throw_sweep(tmp_path_factory):
    cache = tmp_path_factory.mktemp('cache')
    setting = env.default_setting()
    chunks = env.throw_chunks([0.85], [16.0], [-23.0, 0.0], chunk_size=2)
    cells = [c for ch in env.run_chunks(setting, chunks, cache_dir=str(cache)) for c in ch]
    return setting, chunks, cells, cache


def test_throw_cells_carry_inputs_figures_and_a_verdict(small_throw_sweep):
    _, _, cells, _ = small_throw_sweep
    assert {c['law'] for c in cells} == {'off', 'pd'} and len(cells) == 4
    rated = ROBOT.wheel_rated_force_n
    for c in cells:
        assert {'height_m', 'roll_deg', 'pitch_deg', 'roll_deg_at_touchdown',
                'touchdown_time_s', 'peak_accel_g', 'success', 'landed_level', 'outcome',
                'body_strike', 'peak_wheel_force_n', 'ready_s'} <= set(c)
        # the verdict is survival: upright, no body strike, every wheel within its rating
        assert c['success'] == (c['outcome'] == 'upright' and not c['body_strike']
                                and max(c['peak_wheel_force_n']) < rated), c
    paper = {c['law']: c for c in cells if c['pitch_deg'] == -23.0}
    assert paper['pd']['landed_level'] and not paper['off']['landed_level'], \
        "the paper's drop: level with the controller, 23 deg off without"
    assert paper['pd']['outcome'] == paper['off']['outcome'] == 'upright'
    assert abs(paper['off']['true_pitch_deg_at_touchdown'] + 23.0) < 1.0
    json.dumps(cells)    # every value is JSON


def test_an_interrupted_sweep_resumes_from_the_cache(small_throw_sweep, monkeypatch):
    setting, chunks, cells, cache = small_throw_sweep

    def boom(*a, **k):
        raise AssertionError('a cached chunk ran again')
    monkeypatch.setattr(runner, 'run_chunk', boom)
    again = [c for ch in env.run_chunks(setting, chunks, cache_dir=str(cache)) for c in ch]
    assert again == cells


def test_dask_gives_the_local_results(small_throw_sweep):
    distributed = pytest.importorskip('distributed')
    setting, chunks, cells, _ = small_throw_sweep
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = [c for ch in env.run_chunks(setting, chunks,
                                             dask_address=cluster.scheduler_address)
                  for c in ch]
    assert remote == cells


def test_monte_carlo_summary():
    chunks = env.monte_carlo_chunks({'scenario': 'drop'}, 3, seed=1, laws=('pd',), chunk_size=1)
    assert len(chunks) == 3 and chunks[0].draws[0].robot != chunks[1].draws[0].robot
    again = env.monte_carlo_chunks({'scenario': 'drop'}, 3, seed=1, laws=('pd',), chunk_size=1)
    assert chunks == again, 'the same seed draws the same robots'
    cells = [{'law': 'pd', 'success': ok, 'draws': {'a': a, 'b': 1.0},
              'true_roll_deg_at_touchdown': e, 'true_pitch_deg_at_touchdown': 0.0}
             for a, e, ok in ((1.0, 1.0, True), (2.0, 5.0, True), (3.0, 20.0, False))]
    s = env.summarise_monte_carlo(cells)['pd']
    assert s['success_rate'] == pytest.approx(2 / 3)
    assert s['ranking'][0] == {'parameter': 'a', 'spearman_rho': pytest.approx(1.0)}
    assert 0.0 < s['success_rate_95'][0] < 2 / 3 < s['success_rate_95'][1] <= 1.0


def test_cli_refuses_bad_input(capsys):
    assert env.main(['throw', '--height', '1e308']) == 2
    assert 'outside' in capsys.readouterr().err
    assert env.main(['monte-carlo', '--scenario', 'nope']) == 2
    assert env.main(['throw', '--plot', '/proc/nope/x.png']) == 2
    capsys.readouterr()
    for argv, words in ((['throw', '--laws', 'pd,magic'], 'choose from off, pd, min-time'),
                        (['tumble', '--axes', 'spin'], 'choose from roll, pitch, yaw'),
                        (['tumble', '--cases', 'drive-off'], 'starts on the ground'),
                        (['tumble', '--cases', 'drop:flying'], 'SCENARIO:driving'),
                        (['monte-carlo', '--detection', '-1'], '--detection'),
                        (['monte-carlo', '--yaw-rate', '9999'], 'yaw_rate_deg_s 9999')):
        assert env.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert words in err and err.count('\n') == 1 and 'Traceback' not in err, err


def test_quantile_interval_is_the_order_statistics_of_the_binomial():
    x = list(range(100, 0, -1))              # 1..100, unsorted
    assert env.quantile_interval(x, 0.5) == (40.0, 61.0), 'the textbook median interval'
    lo, hi = env.quantile_interval(range(1, 201), 0.95)
    assert (lo, hi) == (184.0, 197.0)   # P(B <= 183) = 0.024, P(B <= 196) = 0.991
    assert env.quantile_interval(range(71), 0.95)[1] is None, 'n < 72: no upper end'
    assert env.quantile_interval(range(72), 0.95)[1] == 71.0


def _cell(law, case, err, rate, **draws):
    sc, _, how = case.partition(':')
    return {'law': law, 'scenario': sc, **({'from_driving': True} if how else {}),
            'true_roll_deg_at_touchdown': err,
            'true_pitch_deg_at_touchdown': None if err is None else -0.5 * err,
            'true_rate_rad_s_at_touchdown': rate, 'draws': draws}


def test_robustness_summary_per_case_and_law():
    rates = [0.01 * ((7 * k) % 20) for k in range(20)]    # in another order than errors
    cells = [_cell(law, case, e * (3 if law == 'pd' else 1), r, a=e, b=-r)
             for case in ('drop', 'drop:driving')
             for law in ('pd', 'min-time')
             for e, r in zip(range(1, 21), rates)]
    cells.append(_cell('min-time', 'drop', None, None, a=0.0, b=0.0))     # never landed
    rows = env.summarise_robustness(cells)
    assert [(r['case'], r['law']) for r in rows] == [
        ('drop, preset', 'pd'), ('drop, preset', 'min-time'),
        ('drop, from driving', 'pd'), ('drop, from driving', 'min-time')]
    pd, mt, _, mt_fd = rows
    assert pd['samples'] == 20 and mt['samples'] == 21 and mt['landed'] == 20
    assert mt['error_deg_max'] == 180.0, 'a throw that never landed counts as 180 deg'
    assert mt['rate_rad_s_max'] == float('inf') and mt['error_deg_p'] == pytest.approx(20.0)
    assert env.percentile([3.0, 1.0, 2.0, float('inf')], 0.5) == 2.5
    assert env.percentile([1.0, float('inf')], 0.95) == float('inf')
    assert mt_fd['error_deg_p'] == pytest.approx(19.05) and mt_fd['rate_rad_s_p'] == \
        pytest.approx(0.1805)
    assert mt_fd['error_deg_p_95'] == [17.0, None], 'n = 20: no upper end'
    assert not mt_fd['meets_targets']
    assert pd['ranking_error'][0] == {'parameter': 'a', 'spearman_rho': pytest.approx(1.0)}
    assert pd['ranking_rate'][0] == {'parameter': 'b', 'spearman_rho': pytest.approx(-1.0)}
    ok = env.summarise_robustness([_cell('pd', 'ledge', 1.0, 0.2, a=1.0)] * 5)[0]
    assert ok['meets_targets'] and ok['case'] == 'ledge, preset'


def test_tumble_verdicts():
    base = {'scenario': 'drop', 'tumble_axis': 'yaw'}
    cells = []
    for rate, pd_err, mt_err in ((45.0, 3.0, 1.0), (90.0, 8.0, 5.0), (-90.0, 4.0, 6.0),
                                 (-45.0, 2.7288914963344320, 2.7288914963344317)):
        for law, e in (('pd', pd_err), ('min-time', mt_err)):
            cells.append({**base, 'tumble_rate_deg_s': rate, 'law': law,
                          'true_roll_deg_at_touchdown': e, 'true_pitch_deg_at_touchdown': 0.0,
                          'true_rate_rad_s_at_touchdown': 0.1})
    rows = {r['rate_deg_s']: r for r in env.summarise_tumble(cells)}
    assert rows[45.0]['min_time_within_2_deg'] and rows[45.0]['min_time_beats_pd'] is None
    assert not rows[90.0]['min_time_within_2_deg'] and rows[90.0]['min_time_beats_pd']
    assert rows[-90.0]['min_time_beats_pd'] is False
    # handed over to pd: the same landing, to rounding, does not beat it
    assert rows[-45.0]['min_time_beats_pd'] is False
    assert rows[90.0]['pd_error_deg'] == 8.0 and rows[90.0]['min-time_error_deg'] == 5.0


def test_a_chunk_is_not_taken_from_the_cache_once_the_code_changed(tmp_path, monkeypatch):
    setting = env.default_setting()
    chunk = env.throw_chunks([0.85], [16.0], [-23.0], laws=('off',))[0]
    path = tmp_path / f'{chunk.key(setting)}.json'
    path.write_text('[{"cached": true}]')
    assert env.run_chunks(setting, [chunk], cache_dir=str(tmp_path)) == [[{'cached': True}]]
    monkeypatch.setattr(sweeps, '_CODE_DIGEST', ['a law was edited'])
    monkeypatch.setattr(runner, 'run_chunk', lambda s, c: [{'ran': True}])
    assert env.run_chunks(setting, [chunk], cache_dir=str(tmp_path)) == [[{'ran': True}]]


def test_monte_carlo_with_the_detection_fixed():
    chunks = env.monte_carlo_chunks({'scenario': 'drop'}, 2, seed=3, laws=('pd', 'min-time'),
                                    debounce_s=0.04, chunk_size=1)
    assert [c.law for c in chunks] == ['pd', 'min-time', 'pd', 'min-time']
    assert all(c.draws[0].mode == (('freefall_debounce_s', 0.04), ('freefall_still_time_s', 0.0))
               for c in chunks), 'every fall waits 0.04 s, from a still hold too'
    assert 'freefall_debounce_s' not in chunks[0].cells[0]['draws']
    drawn = env.monte_carlo_chunks({'scenario': 'drop'}, 2, seed=3, laws=('pd',), chunk_size=1)
    assert chunks[0].draws[0].robot == drawn[0].draws[0].robot, 'the same robots'
    assert chunks[0].draws[0].sim == drawn[0].draws[0].sim


def test_monte_carlo_paper_cases_with_min_time(capsys, tmp_path):
    """``--paper --laws pd,min-time``: both laws on the same drawn robots in the four cases.

    Two draws (seed 0): min-time lands stiller than pd on the drop and the preset ledge (as
    in all 200 draws of a --paper run; on the ledge from driving only in 110 of 200).
    """
    plot = tmp_path / 'mc.png'
    assert env.main(['monte-carlo', '--paper', '--samples', '2', '--laws', 'pd,min-time',
                     '--detection', '0.04', '--cache', '', '--workers', '1', '--json',
                     '--plot', str(plot)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert plot.stat().st_size > 10000, 'the complementary CDFs'
    assert [(t['case'], t['law']) for t in doc['tails']] == [
        (r['case'], r['law']) for r in doc['robustness']]
    for t in doc['tails']:
        assert {'p50', 'p95', 'p99', 'p99.9', 'max', 'p99.9_95'} <= set(t['error_deg'])
        assert {'p50', 'p95', 'p99', 'p99.9', 'max'} <= set(t['rate_rad_s'])
        assert len(t['worst']) == 2 and 'draws' in t['worst'][0]
        assert len(t['failure_rate_95']) == 2 and t['tail_ranking_error']
    assert [(p['case'], p['first'], p['second'], p['pairs']) for p in doc['paired']] == [
        (case, 'pd', 'min-time', 2) for case in ('drop, preset', 'drop, from driving',
                                                 'ledge, preset', 'ledge, from driving')]
    assert all(p['worse_by_more_than_1_deg'] in (0, 1, 2) for p in doc['paired'])
    rows = doc['robustness']
    assert [(r['case'], r['law']) for r in rows] == [
        (case, law) for case in ('drop, preset', 'drop, from driving', 'ledge, preset',
                                 'ledge, from driving') for law in ('pd', 'min-time')]
    assert {c['law'] for c in doc['cells']} == {'pd', 'min-time'} and len(doc['cells']) == 16
    for pd, mt in zip(rows[::2], rows[1::2]):
        assert pd['samples'] == mt['samples'] == 2 and mt['landed'] == 2
        if pd['case'] != 'ledge, from driving':
            assert mt['rate_rad_s_p'] < pd['rate_rad_s_p'], (pd, mt)
    draws = {json.dumps(c['draws'], sort_keys=True) for c in doc['cells']}
    assert len(draws) == 2, 'every case and law flies the same two robots'


def test_tumble_sweep_prints_each_cell(capsys):
    assert env.main(['tumble', '--cases', 'drop', '--axes', 'roll,yaw', '--rates', '45',
                     '--cache', '', '--workers', '1']) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.startswith('    drop, preset')]
    assert [r[2:4] for r in rows] == [['roll', '45'], ['yaw', '45']], out
    for r in rows:
        pd, mt = float(r[4]), float(r[7])
        verdict = ' '.join(r[10:])
        assert verdict == ('yes' if mt <= 2.0 else 'no, beats pd' if mt < pd
                           else 'no, does not beat pd'), r


def test_tumble_with_the_detection_fixed(capsys):
    """``--detection 0.04``: the drop from the fixture waits 40 ms, not the still hold's 10.

    (At rate 0: released with a rate, the gyro is not still at the release, so 40 ms anyway.)
    """
    delays = {}
    for extra in ([], ['--detection', '0.04']):
        assert env.main(['tumble', '--cases', 'drop', '--axes', 'yaw', '--rates', '0',
                         '--laws', 'pd', '--cache', '', '--workers', '1', '--json',
                         *extra]) == 0
        cell, = json.loads(capsys.readouterr().out)['cells']
        delays[bool(extra)] = cell['detection_delay_s']
    assert delays[True] == pytest.approx(0.04, abs=1e-6)
    assert delays[False] == pytest.approx(0.01, abs=1e-6)


def test_monte_carlo_of_a_tumbling_release(capsys):
    """``--yaw-rate`` etc.: every draw starts with that rate (the MPC's flights)."""
    assert env.main(['monte-carlo', '--scenario', 'drop', '--yaw-rate', '-90', '--samples',
                     '2', '--laws', 'pd', '--detection', '0.04', '--cache', '', '--workers',
                     '1', '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [c['yaw_rate_deg_s'] for c in doc['cells']] == [-90.0, -90.0]
    still = env.monte_carlo_chunks({'scenario': 'drop'}, 1)[0].cells[0]
    assert 'yaw_rate_deg_s' not in still


def test_the_tumble_sweep_takes_the_noise_seed():
    a = env.tumble_chunks([('drop', False)], ['roll'], [45.0])
    b = env.tumble_chunks([('drop', False)], ['roll'], [45.0], seed=1)
    assert [c.cells for c in a] == [c.cells for c in b]
    assert [c.seed for c in a] == [0, 0] and all(c.seed != 0 for c in b)


def test_tails_per_case_and_law():
    """p50..p99.9 with order-statistic intervals, failures with Wilson's, the ten worst."""
    n = 4000
    cells = [_cell('pd', 'drop', 0.001 * k, 0.0001 * k, a=float(k % 7), b=float(k))
             for k in range(n)]
    for c in cells:
        c['success'] = c['true_roll_deg_at_touchdown'] <= 3.8005
        c['sample'] = int(round(c['true_roll_deg_at_touchdown'] * 1000))
    row, = env.summarise_tails(cells)
    assert (row['case'], row['law'], row['samples']) == ('drop, preset', 'pd', n)
    e = row['error_deg']
    assert e['p50'] == pytest.approx(env.percentile([0.001 * k for k in range(n)], 0.5))
    assert e['max'] == pytest.approx(3.999)
    for key, q in (('p50', 0.5), ('p95', 0.95), ('p99', 0.99), ('p99.9', 0.999)):
        lo, hi = e[key + '_95']
        assert lo < e[key] < hi, key
        assert [lo, hi] == list(env.quantile_interval([0.001 * k for k in range(n)], q))
    assert row['failures'] == 199 and row['failure_rate'] == pytest.approx(199 / n)
    lo, hi = row['failure_rate_95']
    assert (lo, hi) == env.wilson_interval(199, n)
    assert [w['sample'] for w in row['worst']] == list(range(3999, 3989, -1))
    assert row['worst'][0]['draws'] == {'a': 3999 % 7, 'b': 3999.0}
    few, = env.summarise_tails(cells[:200])
    assert few['error_deg']['p99.9_95'][1] is None, '200 draws: no upper end for p99.9'


def test_the_tail_ranking_finds_what_moves_the_tail_not_the_median():
    """'bulk' orders most draws (Spearman), 'rare' makes the worst 5 %: rare ranks first."""
    rng = __import__('numpy').random.default_rng(0)
    cells = []
    for k in range(2000):
        bulk, rare = float(rng.uniform()), float(rng.uniform())
        err = bulk + (20.0 * (rare - 0.8) if rare > 0.8 and rng.uniform() < 0.3 else 0.0)
        cells.append(_cell('pd', 'drop', err, 0.1, bulk=bulk, rare=rare))
        cells[-1]['success'] = True
    row, = env.summarise_tails(cells)
    rank = row['tail_ranking_error']
    assert rank[0]['parameter'] == 'rare' and rank[0]['tail_shift'] > 1.0
    assert rank[0]['tail_share_high_quarter'] > 0.9
    rho = {r['parameter']: r['spearman_rho'] for r in rank}
    assert rho['bulk'] > rho['rare'], 'the median view ranks them the other way'


def test_draw_by_draw_against_the_first_law():
    cells = []
    for k in range(10):
        for law, e in (('pd', 1.0 + k), ('min-time', 1.0 + k + (2.5 if k == 4 else
                                                               1.5 if k == 7 else -0.5))):
            c = _cell(law, 'drop', e, 0.1, a=float(k))
            c['sample'] = k
            cells.append(c)
    cells.append({**_cell('min-time', 'ledge', 1.0, 0.1), 'sample': 0})   # no pd: no pair
    row, = env.summarise_paired(cells, ('pd', 'min-time'))
    assert (row['case'], row['first'], row['second'], row['pairs']) == \
        ('drop, preset', 'pd', 'min-time', 10)
    assert row['worst_difference_deg'] == pytest.approx(2.5) and row['worst_sample'] == 4
    assert row['worst_first_error_deg'] == 5.0 and row['worst_second_error_deg'] == 7.5
    assert row['worse_by_more_than_1_deg'] == 2 and row['better_by_more_than_1_deg'] == 0
    assert row['best_difference_deg'] == pytest.approx(-0.5)
    assert env.summarise_paired(cells, ('pd',)) == []
