"""The surrogate residual whose exact derivative is the Jacobian of the PFEM mechanical step.

The return map gives, per cell, the deviatoric Kirchhoff stress s_k at the Newton iterate, the
incremental Almansi strain e_k there and the consistent tangent D_k = ∂s/∂e (Voigt, engineering
shear) at a fixed pushed-forward stress dev(f τ_n fᵀ). In the residual, s is a cell coefficient;
to get the Jacobian of the true residual from UFL, s is replaced by its linearization about the
iterate,

    s(Δu) ≈ s_k + D_k : (e(Δu) − e_k) + D_k : W (π(Δu) − π_k) / (2μ),

π = dev(f τ_n fᵀ) the pushed stress of the trial state (f = I + ∇Δu, τ_n the converged Kirchhoff
stress), π_k its value at the iterate, and W = diag(1, 1, 1, 2). The trial stress is
s_trial = π + 2μ dev e, so a change δπ acts on s as the strain change W δπ / (2μ) does (δπ is
deviatoric, and P W δπ = δπ for the projection P = ∂ dev e/∂ε of the tangent). Its value at the
iterate is s_k (so the surrogate residual equals the true one there; this matters, since the
derivative of the updated-Lagrangian form multiplies the stress's value by the variation of
f⁻¹ det f: leaving out the constants e_k or π_k breaks the Jacobian) and its derivative holds
the geometric terms of the updated-Lagrangian form, the material tangent and the push-forward of
τ_n: the exact Jacobian. Without the last term Newton converges only linearly where the material
flows, at a rate of about ‖τ_n‖ over the plastic stiffness (docs/model.md §5.6).
Pure UFL: the caller differentiates it with ``ufl.derivative``.
"""

import ufl

__all__ = ["almansi_voigt", "in_plane", "linearized_stress", "pushed_stress_voigt"]


def almansi_voigt(du: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
    """Incremental Almansi strain e = ½(1 − f⁻ᵀ f⁻¹), f = I + ∇Δu, as the Voigt 4-vector
    ``[e_xx, e_yy, e_zz = 0, 2 e_xy]`` (plane strain, engineering shear)."""
    f = ufl.Identity(2) + ufl.grad(du)
    finv = ufl.inv(f)
    e = 0.5 * (ufl.Identity(2) - finv.T * finv)
    return ufl.as_vector((e[0, 0], e[1, 1], 0.0, 2.0 * e[0, 1]))


def in_plane(s4: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
    """The in-plane 2×2 tensor of a stress 4-vector ``[xx, yy, zz, xy]``."""
    return ufl.as_matrix(((s4[0], s4[3]), (s4[3], s4[1])))


def pushed_stress_voigt(du: ufl.core.expr.Expr, tau_n: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
    """W dev(f τ_n fᵀ) as the strain-like 4-vector ``[xx, yy, zz, 2 xy]`` (plane strain: f_zz = 1),
    for the Kirchhoff stress ``tau_n`` = ``[xx, yy, zz, xy]`` (tensor components, pressure
    included) of the converged state."""
    f = ufl.Identity(2) + ufl.grad(du)
    push = f * in_plane(tau_n) * f.T
    mean = (push[0, 0] + push[1, 1] + tau_n[2]) / 3.0
    return ufl.as_vector((push[0, 0] - mean, push[1, 1] - mean, tau_n[2] - mean, 2.0 * push[0, 1]))


def linearized_stress(
    s_k: ufl.core.expr.Expr,
    D_k: ufl.core.expr.Expr,
    e_k: ufl.core.expr.Expr,
    du: ufl.core.expr.Expr,
    *,
    tau_n: ufl.core.expr.Expr | None = None,
    push_k: ufl.core.expr.Expr | None = None,
    two_mu: ufl.core.expr.Expr | None = None,
) -> ufl.core.expr.Expr:
    """``s_k + D_k : (e(Δu) − e_k) + D_k : (W π(Δu) − push_k) / (2μ)``: the stress linearized
    about the Newton iterate; ``push_k`` is :func:`pushed_stress_voigt` at the iterate. Without
    ``tau_n`` the push-forward is held fixed (the term is left out)."""
    s = s_k + ufl.dot(D_k, almansi_voigt(du) - e_k)
    if tau_n is None:
        return s
    return s + ufl.dot(D_k, pushed_stress_voigt(du, tau_n) - push_k) / two_mu
