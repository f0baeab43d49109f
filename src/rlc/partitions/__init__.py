"""Knowledge: the inverse-dynamics partition ``u = A(x̄,t) γ(t) + g − M σ̇`` (eqs. 7–10, 24–28)."""
