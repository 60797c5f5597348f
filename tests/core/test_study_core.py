"""The study's core options, each against a known answer: the parts of A that x_a leaves out,
the equal initialisation Ĵ_a(0) = M Ĵ_x(0), the oracle baseline on a linear plant, the
null-space share, the joint-limit gradient and the probing signal."""

import numpy as np
import pytest
from test_closed_loop_linear import K_A, K_X, PAPER_J_A0, PAPER_J_X0, X_D, true_point_jacobian

from avs_cli.core.controller import (
    EXCITATION_FREQS,
    control_eq14,
    control_oracle_ibvs,
    eq14_terms,
    excitation,
    joint_limit_gradient,
    null_share,
)
from avs_cli.core.features import (
    FeatureConfig,
    affine_distortion,
    affine_model,
    affine_point_map,
    fit_affine,
    similarity_matrix,
)


def rot(phi):
    return similarity_matrix(1.0, phi)


@pytest.mark.parametrize("lam, phi", [(1.0, 0.0), (1.3, 0.4), (0.7, -1.2)])
def test_a_similarity_has_no_shear_and_no_aspect(lam, phi):
    shear, aspect = affine_distortion(similarity_matrix(lam, phi))
    assert abs(shear) < 1e-15 and abs(aspect) < 1e-15


def test_shear_and_aspect_known_answers():
    # a stretch along x against y (a tilt about the image y axis foreshortens x): aspect only
    s = 1.1
    shear, aspect = affine_distortion(np.diag([s, 1.0]))
    lam = np.sqrt(s)
    assert shear == pytest.approx(0.0, abs=1e-15)
    assert aspect == pytest.approx((s - 1.0) / (2.0 * lam), rel=1e-12)
    # foreshortened y (a tilt about the image x axis): negative aspect
    assert affine_distortion(np.diag([1.0, 0.9]))[1] == pytest.approx(0.1 / (2 * np.sqrt(0.9)), rel=1e-12)
    # a symmetric shear [[1, e], [e, 1]]: shear e/λ, no aspect
    e = 0.05
    shear, aspect = affine_distortion(np.array([[1.0, e], [e, 1.0]]))
    assert shear == pytest.approx(e / np.sqrt(1 - e * e), rel=1e-12) and aspect == pytest.approx(0.0, abs=1e-15)
    # the split: A = λR(φ)·D is (σ1 - σ2)/(σ1 + σ2) away from a similarity, whatever φ
    D = np.diag([1.2, 0.8])
    for phi in (0.0, 0.3, 1.0):
        shear, aspect = affine_distortion(2.0 * rot(phi) @ D)
        lam = np.sqrt(np.linalg.det(2.0 * rot(phi) @ D))
        A = 2.0 * rot(phi) @ D
        p_q = np.hypot(A.trace() / 2, (A[0, 1] - A[1, 0]) / 2)
        assert np.hypot(shear, aspect) * lam / p_q == pytest.approx(0.4 / 2.0, rel=1e-12)
    # a reflection (det A <= 0) is a degenerate fit
    assert affine_distortion(np.diag([1.0, -1.0])) == (0.0, 0.0)


@pytest.mark.parametrize("angle_unit", ["deg", "rad"])
@pytest.mark.parametrize("lambda_scale", [1.0, 100.0])
def test_equal_initialisation_map_matches_finite_differences_of_eqs_9_to_12(angle_unit, lambda_scale):
    xd = np.array([[101.0, 118.0], [305.0, 111.0], [312.0, 331.0], [88.0, 297.0]])
    cfg = FeatureConfig(angle_unit=angle_unit, lambda_scale=lambda_scale)
    model = affine_model(xd, xd.mean(0), cfg)
    M = affine_point_map(model, cfg)
    h = 1e-5
    J = np.zeros((4, 8))
    for j in range(8):
        up, down = xd.reshape(-1).copy(), xd.reshape(-1).copy()
        up[j] += h
        down[j] -= h
        a_up = fit_affine(up.reshape(-1, 2), model, cfg).x_a
        J[:, j] = (a_up - fit_affine(down.reshape(-1, 2), model, cfg).x_a) / (2 * h)
    J[2] *= lambda_scale
    np.testing.assert_allclose(M, J, rtol=1e-6, atol=1e-9 * np.abs(M).max())
    # Ĵ_a(0) = M Ĵ_x(0) predicts the affine change of a small joint step on the linear plant
    J_x = true_point_jacobian(0)
    u = np.array([0.01, -0.02, 0.015, 0.0, 0.01, -0.01])
    x1 = xd.reshape(-1) + J_x @ u
    da = fit_affine(x1.reshape(-1, 2), model, cfg).x_a - fit_affine(xd, model, cfg).x_a
    da[2] *= lambda_scale
    np.testing.assert_allclose((M @ J_x) @ u, da, rtol=2e-3, atol=1e-6)


def test_eq14_terms_add_up_to_eq14_bit_for_bit():
    rng = np.random.default_rng(3)
    e_a, e_x = rng.normal(size=4), rng.normal(size=8)
    for mu in (0.0, 5.0):
        u_a, u_null = eq14_terms(PAPER_J_A0, PAPER_J_X0, e_a, e_x, K_A, K_X, 1e-6, mu)
        assert np.array_equal(u_a + u_null, control_eq14(PAPER_J_A0, PAPER_J_X0, e_a, e_x, K_A, K_X, 1e-6, mu))
    assert null_share(np.zeros(6), np.zeros(6)) == 0.0
    assert null_share(np.array([3.0, 4.0]), np.array([0.0, 2.5])) == pytest.approx(0.5)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_oracle_converges_on_a_linear_plant(seed):
    J_true = true_point_jacobian(seed)
    rng = np.random.default_rng(seed)
    x = X_D.reshape(-1) + rng.normal(0.0, 15.0, 8)
    # a reachable start: the error lies in the range of J (6 of the 8 point directions)
    x = X_D.reshape(-1) + J_true @ np.linalg.lstsq(J_true, x - X_D.reshape(-1), rcond=None)[0]
    e0 = np.linalg.norm(X_D.reshape(-1) - x)
    for _ in range(60):
        x = x + J_true @ control_oracle_ibvs(J_true, X_D.reshape(-1) - x, 0.2 * np.eye(8), 1e-6)
    assert np.linalg.norm(X_D.reshape(-1) - x) < 1e-5 * e0  # 0.8^60 = 1.5e-6


def test_joint_limit_gradient_known_answers():
    lower, upper = np.array([-90.0, 0.0]), np.array([90.0, 100.0])
    np.testing.assert_allclose(joint_limit_gradient(np.array([0.0, 50.0]), lower, upper, 0.2), [0.0, 0.0])
    np.testing.assert_allclose(joint_limit_gradient(np.array([90.0, 0.0]), lower, upper, 0.2), [-0.2, 0.2])
    np.testing.assert_allclose(joint_limit_gradient(np.array([45.0, 75.0]), lower, upper, 0.2), [-0.1, -0.1])


def test_excitation_is_deterministic_and_spans_every_joint():
    a = np.array([excitation(k, 7, 0.1) for k in range(60)])
    assert np.array_equal(a, np.array([excitation(k, 7, 0.1) for k in range(60)]))
    assert np.all(np.abs(a) <= 0.1)
    assert np.linalg.matrix_rank(a) == 7  # persistently exciting within two seconds
    assert len(set(EXCITATION_FREQS)) == len(EXCITATION_FREQS)
    assert np.array_equal(excitation(0, 6, 0.1), np.zeros(6))
