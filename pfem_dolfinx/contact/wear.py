"""Tool wear rate along the tool surface: Usui's law (docs/wear.md).

Usui, Shirakashi & Kitagawa (1984) write the rate at which the tool surface recedes along its
normal as

    dw/dt = A σ_n v_s exp(−B / T),

with σ_n the contact normal stress, v_s the sliding velocity of the work material over the tool
and T the tool surface temperature (K). The law is an adhesive/diffusive wear law: linear in the
normal stress and the sliding distance per time, thermally activated. For carbide cutting steel
the constants come in two branches, a low-temperature (adhesion/abrasion) one and a
high-temperature (diffusion) one above ``switch_K`` (:class:`UsuiWear`; values and source in
docs/wear.md and the scene keys ``[wear]``).

Where the chip sticks to the tool (the sticking zone near the edge), v_s is the small slip the
regularized Coulomb law leaves there, so the law predicts little wear there and most of it where
the chip slides under a high σ_n at a high T: the crater on the rake face some way up from the
edge, and the flank wear where the machined surface springs back against the flank.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

__all__ = ["UsuiWear"]

Array = npt.NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class UsuiWear:
    """Usui's wear law with a low- and a high-temperature branch.

    Attributes:
        A_per_Pa: Coefficient A below ``switch_K`` (1/Pa: the rate is in m/s for σ_n in Pa and
            v_s in m/s).
        B_K: Activation temperature B below ``switch_K`` (K).
        A_hot_per_Pa: Coefficient A at and above ``switch_K`` (1/Pa).
        B_hot_K: Activation temperature B at and above ``switch_K`` (K).
        switch_K: Tool surface temperature at which the branches change (K).
    """

    A_per_Pa: float
    B_K: float
    A_hot_per_Pa: float
    B_hot_K: float
    switch_K: float

    @classmethod
    def from_scene(cls, section) -> UsuiWear:
        """From the scene's ``[wear]`` section."""
        return cls(
            A_per_Pa=section.A_per_Pa,
            B_K=section.B_K,
            A_hot_per_Pa=section.A_hot_per_Pa,
            B_hot_K=section.B_hot_K,
            switch_K=section.switch_K,
        )

    def rate(self, sigma_n: Array, v_s: Array, T_K: Array) -> Array:
        """Wear rate dw/dt (m/s) for normal stress σ_n ≥ 0 (Pa; negative values, a node
        pulled off the tool, wear nothing), sliding speed v_s (m/s, its magnitude is used) and
        tool surface temperature T (K, > 0)."""
        sigma_n, v_s, T = np.broadcast_arrays(
            np.asarray(sigma_n, dtype=np.float64),
            np.abs(np.asarray(v_s, dtype=np.float64)),
            np.asarray(T_K, dtype=np.float64),
        )
        hot = T >= self.switch_K
        A = np.where(hot, self.A_hot_per_Pa, self.A_per_Pa)
        B = np.where(hot, self.B_hot_K, self.B_K)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            arrhenius = np.where(T > 0.0, np.exp(-B / np.where(T > 0.0, T, 1.0)), 0.0)
        return A * np.maximum(sigma_n, 0.0) * v_s * arrhenius
