"""The body rows both vehicles share (docs/car.md, docs/model.md).

A vehicle's kinetic energy to second order in its small motions couples its
forward motion with pitch (a moment S: the masses that move fore and aft as
it pitches) and its sideways motion with roll (E: those that move sideways as
it rolls); yawing carries those displaced masses round, which adds -c u r phi
and S v r theta to T. Lagrange's equations in the yaw frame then give

    [a11 a12; a12 a22] (du, dq) = (b_u + c phi dr, b_q)
    [b11 b12; b12 b22] (dl, dp) = (b_l - S theta dr, b_p - J dr)
    I_zz dr - c phi du + S theta dl + J dp = b_n

(dl the lateral row's acceleration, dv or a_y = dv + u r as the caller writes
it), with the velocity products in the b's, and J a product of inertia of roll
and yaw (a body rolling about an inclined axis; 0 otherwise). This module
solves them: the yaw row first, with the pairs' accelerations at dr = 0, then
the pairs.
"""
from __future__ import annotations


def symmetric_inverse(a11: float, a12: float, a22: float) -> tuple[float, float, float]:
    """(i11, i12, i22) of the inverse of the symmetric 2x2 matrix [a11 a12; a12 a22]."""
    det = a11 * a22 - a12 * a12
    return a22 / det, -a12 / det, a11 / det


def solve_body_rows(a11: float, a12: float, a22: float, b11: float, b12: float, b22: float, yaw_inertia: float,
                    c_phi: float, s_theta: float, b_u: float, b_q: float, b_l: float, b_p: float,
                    b_n: float, j_pr: float = 0.0) -> tuple[float, float, float, float, float]:
    """(du, dq, dl, dp, dr) of the five rows above; (a11, a12, a22) and (b11, b12, b22) the pairs'
    inverses (symmetric_inverse), c_phi = c phi and s_theta = S theta at the state, j_pr = J.
    (Scalars, not tuples: it runs in every derivative call.)"""
    du0 = a11 * b_u + a12 * b_q
    dl0 = b11 * b_l + b12 * b_p
    if j_pr:
        dp0 = b12 * b_l + b22 * b_p
        dr = (b_n + c_phi * du0 - s_theta * dl0 - j_pr * dp0) / (
            yaw_inertia - a11 * c_phi * c_phi - b11 * s_theta * s_theta
            - (2.0 * b12 * s_theta + b22 * j_pr) * j_pr)
        b_p -= j_pr * dr
    else:
        dr = (b_n + c_phi * du0 - s_theta * dl0) / (yaw_inertia - a11 * c_phi * c_phi - b11 * s_theta * s_theta)
    b_u += c_phi * dr
    b_l -= s_theta * dr
    return (a11 * b_u + a12 * b_q, a12 * b_u + a22 * b_q,
            b11 * b_l + b12 * b_p, b12 * b_l + b22 * b_p, dr)
