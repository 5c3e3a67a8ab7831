"""Learning laws on small known signals: exact expected updates."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import toeplitz

from pyilc.feedback import LinearPD, PDFeedback
from pyilc.laws import PD_LAW_GAINS, NormOptimalLaw, PDGains, TrialData, make_pd_law, toeplitz_gram
from pyilc.signals import ZeroPhaseLowPass, cos_angle, derivative, lead

H = 0.1
PSI1, PHI1, PSI2, PHI2 = 2.0, 0.5, 3.0, 0.25
GAINS = PDGains(psi1=PSI1, phi1=PHI1, psi2=PSI2, phi2=PHI2)



def feedforward(law, history, n):
    """The law's feed-forward of one input as a 1-D array."""
    return law.feedforward(history, n).ravel()

def trial(u, y, yd):
    u, y = np.asarray(u, float), np.asarray(y, float)
    return TrialData(u, y, np.asarray(yd, float) - y)


def test_p_type_update_is_u_plus_psi2_e():
    law = make_pd_law("p", GAINS, H, lead_samples=0)
    t0 = trial([1, 2, 3, 4], [0, 1, 1, 2], [0, 2, 3, 3])
    np.testing.assert_allclose(feedforward(law, [t0], 4), [1, 2, 3, 4] + 3.0 * np.array([0, 1, 2, 1]))
    assert law.feedback([t0], np.zeros(4)) is None


def test_d_type_uses_central_differences_and_the_lead():
    law = make_pd_law("d", GAINS, H, lead_samples=1)
    e = np.array([0.0, 1.0, 4.0, 9.0])
    t0 = TrialData(np.zeros(4), -e, e)
    de = np.array([10.0, 20.0, 40.0, 50.0])  # central differences inside, one-sided at the ends
    np.testing.assert_allclose(derivative(e, H), de)
    np.testing.assert_allclose(feedforward(law, [t0], 4), 0.25 * np.array([20.0, 40.0, 50.0, 50.0]))


def test_pd_type_combines_both_terms():
    law = make_pd_law("pd", GAINS, H, lead_samples=0)
    e = np.array([1.0, 2.0, 2.0])
    t0 = TrialData(np.array([0.5, 0.5, 0.5]), -e, e)
    expected = 0.5 + 3.0 * e + 0.25 * np.gradient(e, H)
    np.testing.assert_allclose(feedforward(law, [t0], 3), expected)


def test_first_trial_has_zero_feedforward_for_every_law():
    for name in PD_LAW_GAINS:
        assert np.all(feedforward(make_pd_law(name, GAINS, H), [], 5) == 0.0), name


def test_cl_pd_keeps_only_the_feedback_and_absorbs_the_total_input():
    law = make_pd_law("cl-pd", GAINS, H)
    t0 = trial([1.0, -1.0, 2.0], [0, 0, 0], [1, 1, 1])
    np.testing.assert_array_equal(feedforward(law, [t0], 3), [1.0, -1.0, 2.0])
    fb = law.feedback([t0], np.array([1.0, 2.0, 4.0]))
    fb.reset()
    # e = 1 - 0.5; then e = 2 - 1.0 (de = 0.5); then e = 4 - 1.0 (de = 2.0)
    assert fb(0, np.array([0.5]))[0] == pytest.approx(2.0 * 0.5)
    assert fb(1, np.array([1.0]))[0] == pytest.approx(2.0 * 1.0 + 0.5 * 0.5 / H)
    assert fb(2, np.array([1.0]))[0] == pytest.approx(2.0 * 3.0 + 0.5 * 2.0 / H)


def test_ocl_pd_has_factor_one_and_both_terms():
    law = make_pd_law("ocl-pd", GAINS, H, lead_samples=0)
    t0, t1 = trial([0, 0, 0], [0, 1, 2], [1, 2, 3]), trial([1, 1, 1], [1, 1, 1], [1, 2, 3])
    assert law.factors([t0, t1]).feedforward == 1.0
    e = t1.e.ravel()
    np.testing.assert_allclose(feedforward(law, [t0, t1], 3), 1.0 + 3.0 * e + 0.25 * np.gradient(e, H))
    fb = law.feedback([t0, t1], np.zeros(3))
    assert fb.kp == 2.0 and fb.kd == pytest.approx(0.5 / H)


def test_ocl_pd_beta_scales_both_terms_by_one_plus_cos_beta_of_the_latest_pair():
    law = make_pd_law("ocl-pd-beta", GAINS, H, lead_samples=0)
    yd = np.array([1.0, 1.0, 1.0])
    t0 = trial([0, 0, 0], [0.0, 0.0, 0.0], yd)   # e0 = (1, 1, 1)
    t1 = trial([1, 1, 1], [0.5, 0.5, 0.5], yd)   # y1 - y0 parallel to e0: cos = 1
    f = law.factors([t0, t1])
    assert f.cos_beta == pytest.approx(1.0) and f.feedforward == pytest.approx(2.0)
    np.testing.assert_allclose(feedforward(law, [t0, t1], 3), 1.0 + 2.0 * 3.0 * t1.e.ravel())
    assert law.feedback([t0, t1], yd).kp == pytest.approx(4.0)
    t2 = trial([1, 1, 1], [0.0, 0.0, 0.0], yd)   # went back: cos = -1, factor 0
    assert law.factors([t1, t2]).feedforward == pytest.approx(0.0)
    np.testing.assert_allclose(feedforward(law, [t1, t2], 3), t2.u.ravel())


def test_angle_factor_edge_cases():
    assert cos_angle(np.zeros(3), np.ones(3)) == 0.0          # zero error
    assert cos_angle(np.ones(3), np.zeros(3)) == 0.0          # output did not change
    assert cos_angle(np.array([1.0, 0]), np.array([0, 2.0])) == 0.0
    assert cos_angle(np.array([1.0, 1]), np.array([-1.0, -1])) == pytest.approx(-1.0)
    law = make_pd_law("ocl-pd-beta", GAINS, H)
    assert law.factors([]).feedforward == 1.0                  # first trial
    one = trial([0, 0], [0, 0], [1, 1])
    assert law.factors([one]).feedforward == 1.0               # one trial: no pair yet
    assert law.factors([one, one]).feedforward == 1.0          # identical outputs: zero norm, cos = 0


def test_angle_option_only_applies_to_the_beta_law():
    assert make_pd_law("ocl-pd", GAINS, H, angle="latest").angle == "none"
    assert make_pd_law("ocl-pd-beta", GAINS, H, angle="none").angle == "none"
    with pytest.raises(ValueError, match="not one of"):
        make_pd_law("ocl-pd-beta", GAINS, H, angle="sometimes")
    with pytest.raises(ValueError, match="law 'xyz'"):
        make_pd_law("xyz", GAINS, H)


def test_lead_shifts_earlier_and_holds_the_end():
    np.testing.assert_array_equal(lead(np.array([1.0, 2, 3, 4]), 2), [3, 4, 4, 4])
    np.testing.assert_array_equal(lead(np.array([1.0, 2]), 0), [1, 2])
    np.testing.assert_array_equal(lead(np.array([1.0, 2]), 5), [2, 2])


def test_q_filter_is_zero_phase_and_low_pass():
    h = 1e-3
    t = np.arange(4000) * h
    q = ZeroPhaseLowPass(5.0, h)
    slow, fast = np.sin(2 * np.pi * 0.5 * t), np.sin(2 * np.pi * 100 * t)
    out = q(slow + fast)
    middle = slice(500, 3500)
    np.testing.assert_allclose(out[middle], slow[middle], atol=2e-3)  # no phase lag at 0.5 Hz
    with pytest.raises(ValueError, match="Nyquist"):
        ZeroPhaseLowPass(600.0, h)


def test_norm_optimal_on_a_first_order_plant_matches_the_closed_form():
    # y[k+1] = a y[k] + b u[k]: pulse response g[m] = b a^(m-1)
    a, b, n = 0.9, 0.5, 6
    g = np.r_[0.0, b * a ** np.arange(n - 1)]
    law = NormOptimalLaw(g, 1.0, weight=0.1, solver="dense")
    G = np.array([[g[i - j + 1] if i >= j else 0.0 for j in range(n - 1)] for i in range(n - 1)])
    np.testing.assert_allclose(law.G, G)
    w = 0.1 * np.linalg.eigvalsh(G.T @ G).max()
    assert law.weight == pytest.approx(w, rel=1e-9)
    e = np.array([0.0, 1.0, 0.5, -0.2, 0.3, 0.1])
    u = np.ones(n)
    du = np.linalg.solve(G.T @ G + w * np.eye(n - 1), G.T @ e[1:])
    expected = u.copy()
    expected[:-1] += du
    expected[-1] = expected[-2]
    np.testing.assert_allclose(feedforward(law, [TrialData(u, -e, e)], n), expected)


def test_norm_optimal_converges_monotonically_on_its_own_model():
    a, b, n = 0.95, 0.2, 40
    g = np.r_[0.0, b * a ** np.arange(n - 1)]
    law = NormOptimalLaw(g, 1.0, weight=1e-4, solver="dense")
    yd = np.sin(np.linspace(0, 3, n))
    u = np.zeros(n)
    history, norms = [], []
    for _ in range(8):
        y = np.r_[0.0, law.G @ u[:-1]]
        history.append(TrialData(u, y, yd - y))
        norms.append(np.linalg.norm((yd - y)[1:]))
        u = feedforward(law, history, n)
    assert all(b < a for a, b in zip(norms, norms[1:]))
    assert norms[-1] < 1e-3 * norms[0]


def test_pd_feedback_factor_scales_gains():
    fb = PDFeedback(LinearPD(np.ones(3), 0, 2.0, 0.1, 0.01, factor=0.5))
    assert fb.kp == 1.0 and fb.kd == pytest.approx(5.0)


def test_zero_gains_for_the_chosen_law_are_refused():
    with pytest.raises(ValueError, match="cl-pd.*psi1, phi1, all 0"):
        make_pd_law("cl-pd", PDGains(psi2=1.0), H)


def test_toeplitz_gram_equals_the_matrix_product():
    rng = np.random.default_rng(3)
    for n in (1, 2, 5, 257):
        g = rng.standard_normal(n)
        G = toeplitz(g, np.zeros(n))
        np.testing.assert_allclose(toeplitz_gram(g), G.T @ G, rtol=0, atol=1e-12 * max(1.0, (g @ g)))


def test_mimo_pd_law_applies_the_gain_matrices_at_every_sample():
    # two inputs, two outputs; psi2 = [[1, 2], [0, -1]], phi2 = [[0, 0.5], [1, 0]] by hand
    psi2, phi2 = np.array([[1.0, 2.0], [0.0, -1.0]]), np.array([[0.0, 0.5], [1.0, 0.0]])
    law = make_pd_law("pd", PDGains(psi2=psi2, phi2=phi2), H, lead_samples=0)
    u = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    e = np.array([[1.0, 0.0], [2.0, 1.0], [0.0, 3.0]])
    de = np.array([[10.0, 10.0], [-5.0, 15.0], [-20.0, 20.0]])  # central inside, one-sided at the ends
    expected = np.array([[u[k, 0] + e[k, 0] + 2 * e[k, 1] + 0.5 * de[k, 1],
                          u[k, 1] - e[k, 1] + de[k, 0]] for k in range(3)])
    np.testing.assert_allclose(law.feedforward([TrialData(u, -e, e)], 3, 2), expected, rtol=1e-12)
    fb = make_pd_law("cl-pd", PDGains(psi1=psi2, phi1=phi2), H).feedback([], np.array([[1.0, 1.0], [2.0, 0.0]]))
    fb.reset()
    first = fb(0, np.array([0.5, 0.0]))       # e = (0.5, 1): psi1 e, no derivative
    np.testing.assert_allclose(first, [0.5 + 2.0, -1.0])
    second = fb(1, np.array([1.0, 1.0]))      # e = (1, -1), de = (0.5, -2)
    np.testing.assert_allclose(second, [1.0 - 2.0 + 0.5 * -2.0 / H, 1.0 + 0.5 / H])


def test_cos_angle_runs_over_the_stacked_outputs():
    e = np.array([[1.0, 0.0], [0.0, 2.0]])
    dy = np.array([[1.0, 1.0], [0.0, 1.0]])
    # <e, dy> = 1 + 2 = 3 over all samples and channels; |e| = sqrt(5), |dy| = sqrt(3)
    assert cos_angle(e, dy) == pytest.approx(3 / np.sqrt(15))


def test_mimo_norm_optimal_update_is_the_block_least_squares_step():
    rng = np.random.default_rng(7)
    n, p, m = 5, 2, 2
    g = np.zeros((n + 1, p, m))
    g[1:] = rng.standard_normal((n, p, m))
    law = NormOptimalLaw(g, 1.0, weight=0.05, solver="dense")
    # G by hand: y_o[k] = sum_i sum_{j<k} g[k-j, o, i] u_i[j], rows (o, k = 1..n), columns (i, j = 0..n-1)
    G = np.zeros((p * n, m * n))
    for o in range(p):
        for i in range(m):
            for k in range(1, n + 1):
                for j in range(k):
                    G[o * n + k - 1, i * n + j] = g[k - j, o, i]
    w = 0.05 * np.linalg.eigvalsh(G.T @ G).max()
    assert law.weight == pytest.approx(w, rel=1e-9)
    u = rng.standard_normal((n + 1, m))
    e = rng.standard_normal((n + 1, p))
    du = np.linalg.solve(G.T @ G + w * np.eye(m * n), G.T @ e[1:].T.ravel())
    expected = u.copy()
    expected[:-1] += du.reshape(m, n).T
    expected[-1] = expected[-2]
    np.testing.assert_allclose(law.feedforward([TrialData(u, -e, e)], n + 1, m), expected, rtol=1e-10)


def test_feedback_delay_uses_the_measurement_of_the_sample_before():
    fb = PDFeedback(LinearPD(np.array([1.0, 2.0, 4.0, 3.0]), 0, 2.0, 0.5, H, delay=1))
    fb.reset()
    e = [1.0 - 0.5, 2.0 - 1.0, 4.0 - 1.0]  # the errors measured at t_0, t_1, t_2
    assert fb(0, np.array([0.5]))[0] == 0.0                       # nothing measured before t_0
    assert fb(1, np.array([1.0]))[0] == pytest.approx(2.0 * e[0])  # e[0], no derivative yet
    assert fb(2, np.array([1.0]))[0] == pytest.approx(2.0 * e[1] + 0.5 * (e[1] - e[0]) / H)
    assert fb(3, np.array([0.0]))[0] == pytest.approx(2.0 * e[2] + 0.5 * (e[2] - e[1]) / H)
    with pytest.raises(ValueError, match="delay = -1 must be >= 0"):
        PDFeedback(LinearPD(np.ones(3), 0, 1.0, 0.0, H, delay=-1))
