"""Index bookkeeping of the MPC NLP: where each stage's variables, constraints and parameters sit.

Decision variables in stage order w = (s_0, u_0, sigma_0, s_1, u_1, sigma_1, ..., s_N, sigma_N);
NLP parameters p = (theta, s_k, P^ref_0..N-1, u_prev); constraints g in stage blocks:
[s_0 - s_k], then per stage i < N [dynamics, obstacles, (disc, sector)], then [obstacles at N]
-- so a solution shifts by whole blocks for warm starts.
"""

from __future__ import annotations

from dataclasses import dataclass

N_STATE = 6  # s = [x, y, psi, u, v, r]


@dataclass(frozen=True)
class NlpLayout:
    """Index bookkeeping of w, g and p."""

    horizon: int
    n_u: int
    n_sigma: int
    n_stage_g: int  # constraints per stage block i < N
    n_theta: int

    @property
    def stage_w(self) -> int:
        return N_STATE + self.n_u + self.n_sigma

    @property
    def n_w(self) -> int:
        return self.horizon * self.stage_w + N_STATE + self.n_sigma

    @property
    def n_g(self) -> int:
        return N_STATE + self.horizon * self.n_stage_g + self.n_sigma

    def state(self, i: int) -> slice:
        k = i * self.stage_w
        return slice(k, k + N_STATE)

    def control(self, i: int) -> slice:
        k = i * self.stage_w + N_STATE
        return slice(k, k + self.n_u)

    def sigma(self, i: int) -> slice:
        k = i * self.stage_w + N_STATE + (self.n_u if i < self.horizon else 0)
        return slice(k, k + self.n_sigma)

    @property
    def p_theta(self) -> slice:
        return slice(0, self.n_theta)

    @property
    def p_state(self) -> slice:
        return slice(self.n_theta, self.n_theta + N_STATE)

    @property
    def p_reference(self) -> slice:
        k = self.n_theta + N_STATE
        return slice(k, k + 2 * self.horizon)

    @property
    def p_previous_input(self) -> slice:
        k = self.n_theta + N_STATE + 2 * self.horizon
        return slice(k, k + self.n_u)

    @property
    def n_p(self) -> int:
        return self.n_theta + N_STATE + 2 * self.horizon + self.n_u
