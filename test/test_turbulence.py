"""Dryden turbulence and the discrete gust (admire_sim_ros.aircraft.turbulence): the sampled process has the
standard's spectra and variances, the streams are reproducible, step() and sample() fly the same
gusts, and bad scenario input is refused with a message that names it."""
import math
import time

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import solve_discrete_lyapunov
from scipy.signal import welch

from admire_sim_ros.aircraft.turbulence import (
    COMPONENTS,
    FT,
    KT,
    POE_ALTITUDE_FT,
    POE_TABLE,
    Dryden,
    DrydenParameters,
    Gust,
    TurbulenceError,
    TurbulenceSpec,
    air_relative,
    discretise,
    dryden_parameters,
    exceedance_sigma,
    gust_at,
    parse_turbulence,
    psd,
    schedule_span_m,
    shaping_filters,
)

V = 147.86          # m/s: the ADMIRE trim at Mach 0.45 / 3000 m (admire_linear.json Vt_mps)
H = 3000.0          # m
DT = 0.01           # s
B_SPAN = 10.0       # m: aero_schedule.json reference_constants.b_ref_m (checked below)
N_STEPS = 2 ** 17   # periods per run of the long record (1311 s)
N_RUNS = 16         # runs of the long record
# Spectral bands (rad/s): 0.1 rad/s up to 60 rad/s = 0.19 of Nyquist (314 rad/s)
EDGES = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 60.0)


@pytest.fixture(scope='module')
def record():
    """A long moderate-turbulence record at 3000 m: (Dryden, samples (N_STEPS, N_RUNS, 6))."""
    d = Dryden(TurbulenceSpec('moderate', seed=3), H, V, B_SPAN, DT, n_runs=N_RUNS)
    return d, d.sample(N_STEPS)


def band_ratios(d, y):
    """Welch estimate / analytic PSD, averaged over each band of EDGES, per component (6, bands).

    Welch (Hann, 2^14 = 164 s segments, half overlap, bins of 0.038 rad/s) over each run,
    averaged over the runs; converted to the one-sided density per rad/s of `psd`.
    """
    f, S = welch(y, fs=1.0 / DT, nperseg=2 ** 14, axis=0)
    S = S.mean(axis=1) / (2.0 * math.pi)
    w = 2.0 * math.pi * f
    bands = [(w >= lo) & (w < hi) for lo, hi in zip(EDGES[:-1], EDGES[1:])]
    return np.array([[S[m, i].sum() / d.psd(c, w[m]).sum() for m in bands]
                     for i, c in enumerate(COMPONENTS)])


# --- the standard's forms ------------------------------------------------------------------------

def test_span_is_the_schedule_reference_span(config_dir):
    assert schedule_span_m(config_dir / 'admire' / 'aero_schedule.json') == B_SPAN


def test_medium_altitude_parameters_come_from_the_exceedance_curves():
    # 3000 m = 9842.5 ft, between the 7500 and 15000 ft points of the 1e-2 / 1e-3 / 1e-5 curves
    h_ft = H / FT
    f = (h_ft - 7500.0) / 7500.0
    for name, row in (('light', (6.7, 4.6)), ('moderate', (10.1, 8.0)), ('severe', (23.6, 22.1))):
        p = dryden_parameters(TurbulenceSpec(name), H)
        expect = ((1 - f) * row[0] + f * row[1]) * FT
        assert p.sigma_u == p.sigma_v == pytest.approx(expect, rel=1e-12)
        assert p.sigma_w == pytest.approx(expect, rel=1e-12)
        assert p.L_u == p.L_v == p.L_w == pytest.approx(1750.0 * FT, rel=1e-12)
    assert dryden_parameters(TurbulenceSpec('moderate'), H).sigma_w == pytest.approx(2.8786, abs=1e-4)
    # at a tabulated altitude the table itself
    for i, h in enumerate(POE_ALTITUDE_FT):
        assert exceedance_sigma(1e-3, h * FT) == pytest.approx(POE_TABLE[1e-3][i] * FT, rel=1e-12)
    p = dryden_parameters(TurbulenceSpec('none'), H)
    assert p.sigma_u == p.sigma_v == p.sigma_w == 0.0


def test_low_altitude_parameters_and_the_interpolation_to_2000_ft():
    for name, w20 in (('light', 15.0), ('moderate', 30.0), ('severe', 45.0)):
        h = 500.0
        k = 0.177 + 0.000823 * h
        p = dryden_parameters(TurbulenceSpec(name), h * FT)
        assert p.sigma_w == pytest.approx(0.1 * w20 * KT, rel=1e-12)
        assert p.sigma_u == p.sigma_v == pytest.approx(0.1 * w20 * KT / k ** 0.4, rel=1e-12)
        assert p.L_w == pytest.approx(h * FT, rel=1e-12)
        assert p.L_u == p.L_v == pytest.approx(h / k ** 1.2 * FT, rel=1e-12)
        # at 1000 ft the low-altitude model is isotropic with L = 1000 ft
        p1 = dryden_parameters(TurbulenceSpec(name), 1000.0 * FT)
        assert p1.L_u == pytest.approx(1000.0 * FT) and p1.L_w == pytest.approx(1000.0 * FT)
        assert p1.sigma_u == pytest.approx(p1.sigma_w, rel=1e-12)
        # 2000 ft: the exceedance curve and 1750 ft; 1500 ft: the mean of the two ends
        p2 = dryden_parameters(TurbulenceSpec(name), 2000.0 * FT)
        assert p2.L_w == pytest.approx(1750.0 * FT)
        pm = dryden_parameters(TurbulenceSpec(name), 1500.0 * FT)
        for a in ('sigma_u', 'sigma_w', 'L_u', 'L_w'):
            assert getattr(pm, a) == pytest.approx(0.5 * (getattr(p1, a) + getattr(p2, a)), rel=1e-12)
    # a given sigma is sigma_w; sigma_u follows the altitude's ratio
    p = dryden_parameters(TurbulenceSpec('custom', sigma_mps=2.0), 500.0 * FT)
    assert p.sigma_w == 2.0 and p.sigma_u == pytest.approx(2.0 / (0.177 + 0.000823 * 500) ** 0.4)
    assert dryden_parameters(TurbulenceSpec('custom', sigma_mps=2.0), H).sigma_u == 2.0


def test_shaping_filters_reproduce_the_analytic_spectra():
    """|C (i w - A)^-1 B|^2 summed over the noises is psd(), component by component, to 1e-10."""
    p = dryden_parameters(TurbulenceSpec('moderate'), H)
    A, B, C = shaping_filters(p, V, B_SPAN)
    for w in (0.0, 0.05, 0.3, 1.0, 7.0, 30.0, 300.0):
        G = C @ np.linalg.solve(1j * w * np.eye(8) - A, B)
        got = (np.abs(G) ** 2).sum(axis=1)
        want = np.array([psd(c, w, p, V, B_SPAN) for c in COMPONENTS])
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-30)    # q_g, r_g: 0 at w = 0


def test_psd_integrates_to_sigma_squared_and_the_discrete_variance_is_exact():
    """The analytic one-sided PSD integrates to sigma^2 (linear components); the discretised
    filter's stationary variance equals the PSD's integral for all six (to 1e-9)."""
    p = dryden_parameters(TurbulenceSpec('severe'), H)
    A, B, C = shaping_filters(p, V, B_SPAN)
    Phi, Qd = discretise(A, B, DT)
    P = solve_discrete_lyapunov(Phi, Qd)
    var = np.diag(C @ P @ C.T)
    for i, c in enumerate(COMPONENTS):
        integral = quad(lambda w: psd(c, w, p, V, B_SPAN), 0.0, np.inf, limit=400,
                        epsabs=0.0, epsrel=1e-11)[0]
        if c in 'uvw':
            assert integral == pytest.approx(p.sigma_w ** 2, rel=1e-9)
        assert var[i] == pytest.approx(integral, rel=1e-9)


def test_discrete_spectrum_is_the_aliased_continuous_one():
    """The exact discretisation's spectrum below Nyquist is the continuous PSD plus its aliases
    sum_k Phi(|w + k w_s|): deterministic, to 1e-8, up to 0.9 of Nyquist (the aliases beyond
    |k| = 2000 summed as an integral, midpoint rule)."""
    p = dryden_parameters(TurbulenceSpec('moderate'), H)
    A, B, C = shaping_filters(p, V, B_SPAN)
    Phi, Qd = discretise(A, B, DT)
    ws = 2.0 * math.pi / DT
    K = 2000
    k = np.arange(-K, K + 1)
    for w in (0.1, 1.0, 10.0, 100.0, 0.9 * ws / 2):
        z = np.exp(1j * w * DT)
        T = C @ np.linalg.inv(z * np.eye(8) - Phi)
        Sd = np.real(np.diag(T @ Qd @ T.conj().T)) * DT / math.pi      # one-sided, per rad/s
        for i, c in enumerate(COMPONENTS):
            alias = psd(c, np.abs(w + k * ws), p, V, B_SPAN).sum()
            alias += sum(quad(lambda x: psd(c, x, p, V, B_SPAN), (K + 0.5) * ws + sign * w, np.inf,
                              epsabs=0.0, epsrel=1e-10)[0] for sign in (1, -1)) / ws
            assert Sd[i] == pytest.approx(alias, rel=1e-8), (c, w)


# --- the sampled process -------------------------------------------------------------------------

def test_sampled_spectra_match_the_analytic_spectra(record):
    """Welch over 16 runs x 1311 s against psd(), band by band, 0.1 ... 60 rad/s.

    Tolerances, from the scatter over 8 seeds (0 ... 7) of this estimate: the 0.1 ... 0.3 rad/s
    band holds 5 bins and scatters by 3.3 ... 3.4 % (1 sigma) for u, v, w, the other bands by
    0.3 ... 2.2 %; the top band carries the aliases of the sampled spectrum, +1.5 % against the
    continuous one. Linear components: 12 % in the lowest band, 6 % above. The rotary ones get
    15 % / 8 %: q_g and r_g rise as omega^2 below V/L = 0.28 rad/s, so the lowest band's power
    sits in its top bins (fewer effective averages: they scatter by 3.7 ... 4.5 % there), and
    the Hann window's resolution biases that steep band by +0.6 % (the expected Welch estimate
    of the analytic spectrum; -0.35 ... +0.05 % for u, v, w); p_g's lowest band scattered by 4.0 %.
    """
    d, y = record
    R = band_ratios(d, y)
    print('band ratios (Welch / analytic):\n', np.round(R, 3))
    tol = np.array([[0.12] + [0.06] * (len(EDGES) - 2)] * 3 + [[0.15] + [0.08] * (len(EDGES) - 2)] * 3)
    assert np.all(np.abs(R - 1.0) < tol), np.round(R, 3)


def test_sampled_variances_are_sigma_squared(record):
    """Variance over 16 runs x 1311 s within 5 % of the analytic one (sigma^2 for u, v, w).

    The estimate's scatter is sqrt(2 tau / T) per run, tau = L/V = 3.6 s for u_g: 7 % per run,
    1.8 % over the 16 runs; measured over seeds 0 ... 5: 1.1 ... 1.6 % for u, v, w.
    """
    d, y = record
    var = y.var(axis=0).mean(axis=0)
    want = np.array([quad(lambda w: d.psd(c, w), 0.0, np.inf, limit=400)[0] for c in COMPONENTS])
    print('variance / analytic:', np.round(var / want, 4))
    assert want[:3] == pytest.approx([d.params.sigma_w ** 2] * 3, rel=1e-9)
    np.testing.assert_allclose(var, want, rtol=0.05)
    assert np.all(np.abs(y.mean(axis=(0, 1))) < 0.05 * np.sqrt(want))


def test_rotary_gusts_have_the_signs_of_the_frame_convention(record):
    """q_g = -dw_g/dx and r_g = +dv_g/dx (x = V t): q_g correlates negatively with the rise of
    w_g over +-0.5 s and r_g positively with that of v_g (measured -0.38 and +0.33); p_g is
    uncorrelated with everything else (its own noise)."""
    _, y = record
    lag = int(0.5 / DT)

    def corr(a, b):
        x = y[lag:-lag, :, a].ravel()
        rise = (y[2 * lag:, :, b] - y[:-2 * lag, :, b]).ravel()
        return np.corrcoef(x, rise)[0, 1]
    assert corr(4, 2) < -0.25
    assert corr(5, 1) > 0.25
    c = np.corrcoef(y[:, :, :].reshape(-1, 6).T)
    assert np.all(np.abs(c[3, [0, 1, 2, 4, 5]]) < 0.05)


# --- streams -------------------------------------------------------------------------------------

def test_step_and_sample_fly_the_same_gusts():
    spec = TurbulenceSpec('severe', seed=11, gusts=(Gust(0.5, 60.0, 4.0, 'w'), Gust(1.0, 30.0, -3.0, 'u')))
    a = Dryden(spec, H, V, B_SPAN, DT, n_runs=3)
    b = Dryden(spec, H, V, B_SPAN, DT, n_runs=3)
    c = Dryden(spec, H, V, B_SPAN, DT, n_runs=3)
    stepped = np.stack([a.step() for _ in range(500)])
    batch = b.sample(500)
    assert batch.shape == (500, 3, 6)
    assert np.max(np.abs(stepped - batch)) < 1e-12
    # interleaved: sample, step, sample continue the one stream (across the 4096-step noise blocks)
    mixed = np.concatenate([c.sample(120), np.stack([c.step() for _ in range(80)]), c.sample(300)])
    assert np.max(np.abs(mixed - batch)) < 1e-12
    assert a.time_s == b.time_s == c.time_s == pytest.approx(5.0)
    long_a = Dryden(spec, H, V, B_SPAN, DT).sample(9000)
    long_b = Dryden(spec, H, V, B_SPAN, DT)
    long_b = np.concatenate([long_b.sample(4100), long_b.sample(4900)])
    assert np.max(np.abs(long_a - long_b)) < 1e-12


def test_streams_sampled_together_fly_their_own_gusts():
    # streams of one intensity advance side by side, others apart, each its own generator;
    # what each gives is what its own sample() gives, and the streams go on from there alike
    def streams():
        return [Dryden(TurbulenceSpec('moderate', seed=3), H, V, B_SPAN, DT),
                Dryden(TurbulenceSpec('severe', seed=4, gusts=(Gust(0.2, 60.0, 4.0, 'v'),)),
                       H, V, B_SPAN, DT, n_runs=2),
                Dryden(TurbulenceSpec('moderate', seed=5), H, V, B_SPAN, DT),
                Dryden(TurbulenceSpec('none'), H, V, B_SPAN, DT),
                Dryden(TurbulenceSpec('moderate', seed=3), H, V, B_SPAN, DT)]
    alone = [d.sample(300) for d in streams()]
    joint = streams()
    together = Dryden.sample_together(joint, 300)
    assert [g.shape for g in together] == [(300, 1, 6), (300, 2, 6), (300, 1, 6), (300, 1, 6),
                                           (300, 1, 6)]
    for a, b in zip(alone, together):
        assert np.max(np.abs(a - b)) < 1e-12
    assert not together[3].any() and np.all(together[0] != together[2])
    assert np.max(np.abs(together[0] - together[4])) < 1e-12          # one seed, one stream
    later = [d.sample(50) for d in joint]
    again = streams()
    for d, b in zip(again, later):
        d.sample(300)
        assert np.max(np.abs(d.sample(50) - b)) < 1e-12
    assert all(d.time_s == pytest.approx(3.5) for d in joint)
    with pytest.raises(TurbulenceError, match='n_steps'):
        Dryden.sample_together(joint, -1)
    with pytest.raises(TurbulenceError, match='Dryden streams'):
        Dryden.sample_together([joint[0], 'moderate'], 10)


def test_same_seed_same_stream_other_seed_other_stream():
    def draw(seed, **kw):
        return Dryden(TurbulenceSpec('moderate', seed=seed), H, V, B_SPAN, DT, **kw).sample(400)
    a, b, c = draw(5, n_runs=4), draw(5, n_runs=4), draw(6, n_runs=4)
    np.testing.assert_array_equal(a, b)
    assert np.all(a != c)
    # each run its own stream, the same whatever the batch: run k is stream first_run + k
    assert np.all(a[:, 0] != a[:, 1])
    # (to rounding: matrix products of other shapes round differently, ~1e-15)
    np.testing.assert_allclose(draw(5, n_runs=1)[:, 0], a[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(draw(5, n_runs=2, first_run=2), a[:, 2:], rtol=1e-12, atol=1e-12)


def test_no_turbulence_is_exactly_zero_and_cheap():
    for spec in (TurbulenceSpec(), TurbulenceSpec('none', seed=4), TurbulenceSpec('custom', sigma_mps=0.0)):
        d = Dryden(spec, H, V, B_SPAN, DT, n_runs=5)
        assert not d.sample(1000).any()
        assert not d.step().any()
    # and nothing to compute: 10000 periods in well under a second (a filter takes ~0.1 s)
    d = Dryden(TurbulenceSpec(), H, V, B_SPAN, DT)
    t0 = time.perf_counter()
    for _ in range(10000):
        d.step()
    assert time.perf_counter() - t0 < 0.5
    # light turbulence where its exceedance curve is zero (above 45000 ft): zeros too
    assert not Dryden(TurbulenceSpec('light'), 50000 * FT, V, B_SPAN, DT).sample(100).any()


# --- discrete gust -------------------------------------------------------------------------------

def test_one_minus_cosine_gust_shape():
    d_m, Vm, t0 = 120.0, 5.0, 2.0
    g = Gust(start_s=t0, length_m=d_m, amplitude_mps=Vm, axis='w')
    x = np.array([-1.0, 0.0, 0.5 * d_m, d_m, 1.5 * d_m, 2 * d_m, 2 * d_m + 1e-6, 5 * d_m])
    out = gust_at(t0 + x / V, [g], V)
    assert out.shape == (8, 6)
    np.testing.assert_allclose(out[:, 2], [0.0, 0.0, Vm / 2, Vm, Vm / 2, 0.0, 0.0, 0.0], atol=1e-12)
    assert out[3, 2] == pytest.approx(Vm, rel=1e-15)          # the peak V_m at x = d_m
    assert out[6, 2] == 0.0 and out[0, 2] == 0.0               # zero outside 0 <= x <= 2 d_m
    assert not np.delete(out, 2, axis=1).any()                 # on its axis only
    # dense: the maximum is V_m, reached at x = d_m
    t = t0 + np.linspace(0.0, 2 * d_m, 2001) / V
    w = gust_at(t, [g], V)[:, 2]
    assert w.max() == pytest.approx(Vm) and np.argmax(w) == 1000
    # gusts on one axis add; the Dryden object adds them at each period's start
    two = gust_at(t0 + d_m / V, [g, Gust(t0, d_m, -2.0, 'w'), Gust(t0, d_m, 1.0, 'v')], V)
    assert two[2] == pytest.approx(Vm - 2.0) and two[1] == pytest.approx(1.0)
    spec = TurbulenceSpec(gusts=(g,))
    y = Dryden(spec, H, V, B_SPAN, DT, n_runs=2).sample(500)
    np.testing.assert_array_equal(y[:, 0], gust_at(np.arange(500) * DT, [g], V))
    np.testing.assert_array_equal(y[:, 1], y[:, 0])


# --- air-relative state --------------------------------------------------------------------------

def test_air_relative():
    n = 4
    rng = np.random.default_rng(0)
    Vs = rng.uniform(100, 200, n)
    al, be = rng.uniform(-0.05, 0.3, n), rng.uniform(-0.2, 0.2, n)
    p, q, r = rng.normal(size=(3, n))
    out = air_relative(Vs, al, be, p, q, r, np.zeros((n, 6)))
    for got, x in zip(out, (Vs, al, be, p, q, r)):
        np.testing.assert_array_equal(got, x)                  # zero gust: the inputs, exactly
    z = np.zeros(n)
    Va, a, b_, *_ = air_relative(Vs, z, z, z, z, z, np.tile([-5.0, 0, 0, 0, 0, 0], (n, 1)))
    np.testing.assert_allclose(Va, Vs + 5.0, rtol=1e-15)       # head-wind gust: +5 m/s
    np.testing.assert_allclose(a, 0.0, atol=1e-15)
    wg = np.array([-4.0, -1.0, 2.0, 6.0])
    Va, a, b_, *_ = air_relative(Vs, z, z, z, z, z, np.column_stack([z, z, wg, z, z, z]))
    np.testing.assert_allclose(a, -np.arctan(wg / Vs), rtol=1e-14)   # air moving down: alpha falls
    np.testing.assert_allclose(Va, np.hypot(Vs, wg), rtol=1e-14)
    vg = np.array([3.0, -2.0, 1.0, 0.5])
    _, a, b_, *_ = air_relative(Vs, z, z, z, z, z, np.column_stack([z, vg, z, z, z, z]))
    np.testing.assert_allclose(b_, -np.arctan(vg / Vs), rtol=1e-14)
    rates = rng.normal(size=(n, 3))
    out = air_relative(Vs, al, be, p, q, r, np.column_stack([np.zeros((n, 3)), rates]))
    np.testing.assert_array_equal(out[0], Vs)
    np.testing.assert_allclose(np.column_stack(out[3:]), np.column_stack([p, q, r]) - rates)
    # a general gust: the body components of the result are the earth-relative ones minus it
    g = rng.normal(size=(n, 6))
    Va, a, b_, *_ = air_relative(Vs, al, be, p, q, r, g)
    body = lambda V_, a_, b__: np.column_stack([V_ * np.cos(a_) * np.cos(b__), V_ * np.sin(b__),  # noqa: E731
                                                V_ * np.sin(a_) * np.cos(b__)])
    np.testing.assert_allclose(body(Va, a, b_), body(Vs, al, be) - g[:, :3], atol=1e-12)


# --- input errors --------------------------------------------------------------------------------

GUST = {'start_s': 2.0, 'length_m': 120, 'amplitude_mps': 5.0, 'axis': 'w'}


def test_parse_turbulence_accepts_the_scenario_section():
    s = parse_turbulence({'intensity': 'moderate', 'seed': 3, 'gusts': [GUST]}, 'turbulence')
    assert s == TurbulenceSpec('moderate', seed=3, gusts=(Gust(2.0, 120.0, 5.0, 'w'),))
    assert parse_turbulence({'sigma_mps': 1.5}, 't') == TurbulenceSpec('custom', sigma_mps=1.5)
    assert parse_turbulence({}, 't').quiet and parse_turbulence(None, 't').quiet


@pytest.mark.parametrize('section, words', [
    ({'intensity': 'strong'}, ['sc: turbulence.intensity', "'strong'", 'light, moderate, severe']),
    ({'sigma_mps': -1.0}, ['sc: turbulence.sigma_mps', '-1.0', 'in [0.0, 20.0]']),
    ({'sigma_mps': float('nan')}, ['turbulence.sigma_mps', 'finite', 'nan']),
    ({'sigma_mps': float('inf')}, ['turbulence.sigma_mps', 'finite', 'inf']),
    ({'sigma_mps': '2'}, ['turbulence.sigma_mps', "'2'"]),
    ({'intensity': 'light', 'sigma_mps': 1.0}, ['turbulence', 'not both']),
    ({'intensity': 'light', 'gain': 2}, ['turbulence', "unknown key(s) ['gain']", 'intensity, sigma_mps']),
    ({'seed': -1}, ['turbulence.seed', 'integer', '-1']),
    ({'seed': 1.5}, ['turbulence.seed', 'integer', '1.5']),
    ({'seed': True}, ['turbulence.seed', 'True']),
    ({'gusts': {'start_s': 1}}, ['turbulence.gusts', 'list']),
    ({'gusts': [dict(GUST, width=3)]}, ['turbulence.gusts[0]', "['width']", 'start_s, length_m']),
    ({'gusts': [{k: v for k, v in GUST.items() if k != 'axis'}]}, ['turbulence.gusts[0]', "['axis']"]),
    ({'gusts': [dict(GUST, axis='q')]}, ['turbulence.gusts[0].axis', "'q'", 'u, v, w']),
    ({'gusts': [dict(GUST, length_m=0)]}, ['turbulence.gusts[0].length_m', 'in (0.0, 10000.0]', 'got 0']),
    ({'gusts': [GUST, dict(GUST, amplitude_mps=float('nan'))]}, ['turbulence.gusts[1].amplitude_mps', 'nan']),
    ({'gusts': [dict(GUST, amplitude_mps=40)]}, ['gusts[0].amplitude_mps', 'in [-30.0, 30.0]', '40']),
    ({'gusts': [dict(GUST, start_s=-0.5)]}, ['gusts[0].start_s', '>= 0', '-0.5']),
    ('moderate', ['sc: turbulence', 'mapping']),
])
def test_parse_turbulence_refuses_bad_input(section, words):
    with pytest.raises(TurbulenceError) as e:
        parse_turbulence(section, 'sc: turbulence')
    for w in words:
        assert w in str(e.value), (w, str(e.value))


@pytest.mark.parametrize('kw, words', [
    ({'dt': 0.0}, ['dt', '> 0', 'got 0.0']),
    ({'dt': -0.01}, ['dt', '> 0', '-0.01']),
    ({'dt': float('nan')}, ['dt', 'nan']),
    ({'airspeed_mps': 0.0}, ['airspeed_mps', '> 0']),
    ({'span_m': float('inf')}, ['span_m', 'inf']),
    ({'altitude_m': 1.0}, ['altitude_m', 'in [3.048, 24384.0]', '1.0']),
    ({'altitude_m': 30000.0}, ['altitude_m', 'in [3.048, 24384.0]', '30000.0']),
    ({'n_runs': 0}, ['n_runs', 'integer', '>= 1']),
    ({'spec': {'intensity': 'light'}}, ['spec', 'TurbulenceSpec']),
])
def test_dryden_refuses_bad_arguments(kw, words):
    args = dict(spec=TurbulenceSpec('light'), altitude_m=H, airspeed_mps=V, span_m=B_SPAN, dt=DT)
    args.update(kw)
    with pytest.raises(TurbulenceError) as e:
        Dryden(**args)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_spec_and_psd_refuse_bad_values():
    with pytest.raises(TurbulenceError, match="intensity.*'heavy'"):
        TurbulenceSpec('heavy')
    with pytest.raises(TurbulenceError, match='sigma_mps goes with intensity'):
        TurbulenceSpec('light', sigma_mps=1.0)
    with pytest.raises(TurbulenceError, match='sigma_mps.*-0.1'):
        TurbulenceSpec('custom', sigma_mps=-0.1)
    with pytest.raises(TurbulenceError, match="axis.*'x'"):
        Gust(0.0, 10.0, 1.0, 'x')
    with pytest.raises(TurbulenceError, match="component.*'s'"):
        psd('s', 1.0, DrydenParameters(1, 1, 1, 1, 1, 1), V, B_SPAN)
    with pytest.raises(TurbulenceError, match='n_steps'):
        Dryden(TurbulenceSpec('light'), H, V, B_SPAN, DT).sample(-1)


def test_the_record_is_stationary_from_the_start():
    """The filter starts from its stationary distribution: over 4000 runs the first period's
    variance is sigma^2 (within 12 %: the estimate scatters by sqrt(2/4000) = 2.2 %), where a
    filter started at rest would give 0."""
    d = Dryden(TurbulenceSpec('moderate', seed=9), H, V, B_SPAN, DT, n_runs=4000)
    first = d.step()
    want = np.array([quad(lambda w: d.psd(c, w), 0.0, np.inf, limit=400)[0] for c in COMPONENTS])
    np.testing.assert_allclose(first.var(axis=0), want, rtol=0.12)
