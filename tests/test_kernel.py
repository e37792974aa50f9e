"""Influence coefficients (SPEC Sec. 3) and positive definiteness (SPEC Sec. 4)."""

import math

import numpy as np
import pytest

from roughcli.contact.kernel import (
    InfluenceOperator,
    check_positive_definite,
    contact_modulus,
    dense_influence_matrix,
    influence_column,
)
from roughcli.errors import KernelNotPositiveDefiniteError, ParameterError


def test_contact_modulus_steel_on_steel():
    assert contact_modulus(210e9, 0.3, 210e9, 0.3) == pytest.approx(230769.2307692, rel=1e-12)


def test_column_matches_the_integral_of_the_log_kernel():
    # K_ij = -(4/(pi E')) * integral over cell j of ln|x_i - x'| dx'  (l = 1 mm)
    from scipy.integrate import quad

    h, e = 0.01, 1000.0
    col = influence_column(6, h, e)
    for j in range(1, 6):
        val, _ = quad(lambda s: math.log(abs(s)), j * h - h / 2, j * h + h / 2)
        assert col[j] == pytest.approx(-(4 / (math.pi * e)) * val, rel=1e-12)
    # the diagonal: the singular cell, integral of ln|s| over (-h/2, h/2)
    diag = -(4 / (math.pi * e)) * (h * (math.log(h / 2) - 1))
    assert col[0] == pytest.approx(diag, rel=1e-12)


def test_signed_form_not_the_papers_absolute_values():
    # Eq. 2.5 with |.| gives K_ii = 0; the signed form gives a positive diagonal.
    col = influence_column(4, 0.01, 1000.0)
    assert col[0] > 0
    assert np.all(np.diff(col) < 0)  # decays with distance at this scale


def test_fft_matvec_equals_dense():
    rng = np.random.default_rng(0)
    op = InfluenceOperator(257, 0.003, 230769.0)
    p = rng.random(257)
    np.testing.assert_allclose(op.matvec(p), op.dense() @ p, rtol=1e-12, atol=1e-20)
    np.testing.assert_array_equal(op.dense(), dense_influence_matrix(op.column))


@pytest.mark.parametrize("length, sign", [(3.9, 1), (4.1, -1), (10.0, -1)])
def test_smallest_eigenvalue_changes_sign_at_four_reference_lengths(length, sign):
    # SPEC Sec. 4: N = 702, l = 1 mm, dimensionless K (prefactor 1 <=> E' = 4/pi).
    n = 702
    col = influence_column(n, length / n, 4 / math.pi)
    lam = np.linalg.eigvalsh(dense_influence_matrix(col))[0]
    assert np.sign(lam) == sign
    if length == 3.9:
        assert lam == pytest.approx(0.0065, abs=0.0005)
    if length == 10.0:
        assert lam == pytest.approx(-8.3, abs=0.1)


def test_check_positive_definite_message():
    check_positive_definite(3.99, 1.0)
    with pytest.raises(KernelNotPositiveDefiniteError,
                       match=r"section length 10 mm is >= 4 x reference length \(1 mm\).*--load.*--reference-length larger than 2.5 mm"):
        check_positive_definite(10.0, 1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(modulus1=0.0), r"`modulus1` must be a positive Young's modulus in Pa, got 0.0"),
    (dict(poisson2=0.51), r"`poisson2` must lie in \(-1, 0.5\], got 0.51"),
])
def test_contact_modulus_refuses_impossible_materials(kwargs, match):
    args = dict(modulus1=210e9, poisson1=0.3, modulus2=210e9, poisson2=0.3) | kwargs
    with pytest.raises(ParameterError, match=match):
        contact_modulus(**args)


def test_a_rigid_body_adds_no_compliance():
    """SPEC Sec. 1 with E2 -> inf: E' = 2 E1 / (1 - nu1^2) [MPa]; two rigid bodies refused."""
    assert contact_modulus(210e9, 0.3, math.inf, 0.3) == pytest.approx(
        2 * 210e9 / (1 - 0.3**2) / 1e6, rel=1e-15)
    assert contact_modulus(math.inf, 0.25, 70e9, 0.33) == pytest.approx(
        2 * 70e9 / (1 - 0.33**2) / 1e6, rel=1e-15)
    with pytest.raises(ParameterError, match="both inf: two rigid bodies have no contact modulus"):
        contact_modulus(math.inf, 0.3, math.inf, 0.3)


def test_operator_refuses_bad_grid():
    with pytest.raises(ParameterError, match="`pixel_size` must be positive in mm"):
        InfluenceOperator(10, 0.0, 1.0)


def test_an_incompressible_body_has_a_finite_contact_modulus():
    # nu = 0.5 (rubber, seals) is the incompressible limit, not an impossible value:
    # E' = 2 / ((1 - 0.25) / E1 + 0) on a rigid counter-body
    assert contact_modulus(modulus1=10e6, poisson1=0.5, modulus2=math.inf,
                           poisson2=0.3) == pytest.approx(2 * 10e6 / 0.75 / 1e6, rel=1e-15)
