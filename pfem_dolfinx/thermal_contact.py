"""Heat exchange between two bodies through a contact conductance (SPEC §6: tool and chip).

Each body is a :class:`~pfem_dolfinx.thermal.HeatStep` built with ``exchange=True``: its boundary
carries the outward flux h_c (T − T_ext), with h_c the conductance on its contact nodes (zero
elsewhere) and T_ext the partner's temperature there. :class:`ConductanceCoupling` solves one
time step of the coupled pair by staggered (Gauss–Seidel) iteration: body A with T_ext from B,
then B with T_ext from the new A, until the interface temperatures change by less than a
tolerance. At convergence this is the monolithic backward-Euler solution, and with matching
interface nodes the heat that leaves one body enters the other exactly.

Interface nodes are paired by position (:func:`pair_nodes`): the nearest node of the partner
within a tolerance. Serial for now (the two meshes on one rank): a distributed pairing is the
cutting issue's work.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from pfem_dolfinx.thermal import HeatStep

__all__ = [
    "ConductanceCoupling",
    "ConductingBody",
    "CouplingInfo",
    "face_powers",
    "conducting_platen",
    "exchange_powers",
    "pair_nodes",
    "polyline_coordinate",
]


def pair_nodes(
    x_a: npt.NDArray[np.float64], x_b: npt.NDArray[np.float64], *, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i in a, j in b) of nodes closer than ``tol`` (each node of a at most once)."""
    dist, j = cKDTree(x_b).query(x_a, distance_upper_bound=tol)
    i = np.flatnonzero(np.isfinite(dist))
    return i, j[i]


@dataclasses.dataclass(frozen=True)
class CouplingInfo:
    """Outcome of one coupled step."""

    iterations: int
    change_K: float


class ConductanceCoupling:
    """Two heat steps exchanging heat through the conductance ``h_c`` on their contact facets.

    Args:
        a: Heat step of body A (built with ``exchange_facets``).
        b: Heat step of body B (built with ``exchange_facets``).
        pairs: Paired interface nodes (dofs of A's space, dofs of B's space), e.g. from
            :func:`pair_nodes` on the dof coordinates of the contact facets.
        h_c: Contact conductance (W m⁻² K⁻¹).
    """

    def __init__(
        self, a: HeatStep, b: HeatStep, pairs: tuple[np.ndarray, np.ndarray], *, h_c: float
    ) -> None:
        if a.T_ext is None or b.T_ext is None:
            raise ValueError("both heat steps need exchange_facets")
        self.a, self.b = a, b
        self.ia, self.ib = pairs
        for step in (a, b):
            step.constants["h_c"].value = h_c

    def solve(self, dt: float, *, tol_K: float = 1e-9, max_iterations: int = 100) -> CouplingInfo:
        """One backward-Euler step of both bodies, iterated to the coupled solution.

        Raises:
            RuntimeError: If the staggered iteration does not reach ``tol_K``.
        """
        a, b, ia, ib = self.a, self.b, self.ia, self.ib
        change = np.inf
        for it in range(1, max_iterations + 1):
            previous = np.concatenate([a.T.x.array[ia], b.T.x.array[ib]])
            a.T_ext.x.array[ia] = b.T.x.array[ib]
            a.solve(dt)
            b.T_ext.x.array[ib] = a.T.x.array[ia]
            b.solve(dt)
            current = np.concatenate([a.T.x.array[ia], b.T.x.array[ib]])
            change = float(np.max(np.abs(current - previous), initial=0.0))
            if change <= tol_K:
                return CouplingInfo(iterations=it, change_K=change)
        raise RuntimeError(f"thermal contact did not converge: change {change:.3e} K")

    def accept(self) -> None:
        self.a.accept()
        self.b.accept()


class ConductingBody:
    """A conducting rigid body (tool, platen): its mesh, its heat step and its contact surface.

    Only the contact surface exchanges heat; the rest of the body's boundary is adiabatic. The
    surface nodes are kept as small arrays replicated on every rank, ordered by a surface
    coordinate s (arc length along the contact side, given by ``surface_coordinate``), so that
    workpiece nodes on any rank read the surface temperature by linear interpolation in s and put
    their exchanged heat back onto the surface nodes with the same weights: what one body gains
    the other loses, exactly.

    Args:
        mesh: The body's mesh (built once; a rigid body only translates).
        surface_facets: Local boundary facets of the contact surface.
        surface_coordinate: ``points (n, 2) -> s (n,)``, the coordinate along the surface of the
            points' projections onto it (monotone along the surface).
        rho_c: Volumetric heat capacity (J m⁻³ K⁻¹).
        k: Conductivity (W m⁻¹ K⁻¹).
        T0_K: Initial temperature (K).
        petsc_options: PETSc options of the heat solve (prefix ``pfem_heat_``).
    """

    def __init__(
        self,
        mesh,
        *,
        surface_facets: np.ndarray,
        surface_coordinate,
        rho_c: float,
        k: float,
        T0_K: float,
        petsc_options=None,
    ) -> None:
        import ufl
        from dolfinx import fem, la
        from mpi4py import MPI

        comm = mesh.comm
        self.comm = comm
        self.mesh = mesh
        self.rho_c = rho_c
        self.T0 = T0_K
        self.surface_coordinate = surface_coordinate
        mesh.topology.create_connectivity(mesh.topology.dim - 1, mesh.topology.dim)
        space = fem.functionspace(mesh, ("Lagrange", 1))
        self.q_in = fem.Function(space, name="q_in")
        self.heat = HeatStep(
            mesh, rho_c=rho_c, k=k, T0_K=T0_K, boundary_source=self.q_in,
            petsc_options=petsc_options,
        )  # fmt: skip
        self._area = comm.allreduce(
            fem.assemble_scalar(fem.form(1.0 * ufl.dx(domain=mesh))), op=MPI.SUM
        )
        V = self.heat.space
        imap = V.dofmap.index_map
        local = np.unique(
            fem.locate_dofs_topological(V, mesh.topology.dim - 1, surface_facets)
        ).astype(np.int32)
        x = V.tabulate_dof_coordinates()[local, :2]
        glob = imap.local_to_global(local)
        owned = local < imap.size_local
        parts = comm.allgather((glob[owned], x[owned]))
        g_all = np.concatenate([p[0] for p in parts])
        x_all = np.concatenate([p[1] for p in parts]).reshape(-1, 2)
        s_all = surface_coordinate(x_all)
        order = np.argsort(s_all)
        self.face_s = s_all[order]
        self._face_g = g_all[order]
        by_g = np.argsort(self._face_g)
        self._local = local
        self._local_pos = by_g[np.searchsorted(self._face_g[by_g], glob)]
        self._local_owned = owned
        # ∫ φ_j dΓ over the whole boundary: the heat input per area q_j = P_j / ∫ φ_j dΓ then
        # brings exactly P_j into the body (also at the ends of the contact surface)
        phi = fem.assemble_vector(fem.form(ufl.TestFunction(V) * ufl.ds(domain=mesh)))
        phi.scatter_reverse(la.InsertMode.add)
        lengths = np.zeros(self.face_s.size)
        lengths[self._local_pos[owned]] = phi.array[local[owned]]
        self.face_length = comm.allreduce(lengths, op=MPI.SUM)

    def face_temperature(self) -> np.ndarray:
        """Temperature of the current iterate at the surface nodes, replicated on all ranks."""
        from mpi4py import MPI

        out = np.zeros(self.face_s.size)
        own = self._local_owned
        out[self._local_pos[own]] = self.heat.T.x.array[self._local[own]]
        return self.comm.allreduce(out, op=MPI.SUM)

    def set_power(self, power: np.ndarray) -> None:
        """Heat input per surface node (W per m depth, replicated): the source per area."""
        self.q_in.x.array[:] = 0.0
        self.q_in.x.array[self._local] = power[self._local_pos] / self.face_length[self._local_pos]

    def stored_heat(self) -> float:
        """∫ ρc (T − T₀) dA of the body (J per m depth)."""
        return self.heat.enthalpy() - self.rho_c * self.T0 * self._area

    def translate(self, dx: float, dy: float) -> None:
        self.mesh.geometry.x[:, 0] += dx
        self.mesh.geometry.x[:, 1] += dy


def conducting_platen(
    comm,
    *,
    x_range: tuple[float, float],
    face_y: float,
    thickness: float,
    top: bool,
    size: float,
    rho_c: float,
    k: float,
    T0_K: float,
    petsc_options=None,
) -> ConductingBody:
    """A flat conducting platen [x0, x1] × [face, face ± thickness]; s = x along its face."""
    from dolfinx import mesh as dmesh

    y0, y1 = (face_y, face_y + thickness) if top else (face_y - thickness, face_y)
    nx = max(2, int(np.ceil((x_range[1] - x_range[0]) / size)))
    ny = max(2, int(np.ceil(thickness / size)))
    msh = dmesh.create_rectangle(comm, [[x_range[0], y0], [x_range[1], y1]], [nx, ny])
    msh.topology.create_connectivity(1, 2)
    facets = dmesh.locate_entities_boundary(msh, 1, lambda p: np.isclose(p[1], face_y))
    return ConductingBody(
        msh,
        surface_facets=facets,
        surface_coordinate=lambda p: np.asarray(p)[:, 0],
        rho_c=rho_c,
        k=k,
        T0_K=T0_K,
        petsc_options=petsc_options,
    )


def polyline_coordinate(polyline: np.ndarray):
    """``points -> s``: arc length of each point's closest point on an open polyline (m, 2)."""
    a, b = polyline[:-1], polyline[1:]
    seg = b - a
    lengths = np.linalg.norm(seg, axis=1)
    start = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])

    def coordinate(points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        t = np.einsum("nmk,mk->nm", p[:, None, :] - a[None], seg) / lengths**2
        t = np.clip(t, 0.0, 1.0)
        closest = a[None] + t[..., None] * seg[None]
        d = np.linalg.norm(p[:, None, :] - closest, axis=2)
        k = np.argmin(d, axis=1)
        rows = np.arange(p.shape[0])
        return start[k] + t[rows, k] * lengths[k]

    return coordinate


def exchange_powers(
    platen: ConductingBody,
    s: np.ndarray,
    T_nodes: np.ndarray,
    length: np.ndarray,
    active: np.ndarray,
    owned: np.ndarray,
    *,
    h_c: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Heat exchanged through the conductance between workpiece nodes and a platen face.

    Args:
        platen: The conducting body.
        s: Surface coordinate of the workpiece nodes (``platen.surface_coordinate``), (n,).
        T_nodes: Workpiece node temperatures (K).
        length: Tributary boundary length of the nodes (m).
        active: Nodes in contact with this platen.
        owned: Nodes owned by this rank (each node's heat is put on the face once).
        h_c: Conductance (W m⁻² K⁻¹).

    Returns:
        (power into each workpiece node (W/m), power into each platen face node (W/m),
        replicated) with the second equal to minus the sum of the first over all ranks.
    """

    T_p = np.interp(s, platen.face_s, platen.face_temperature())
    p_node = np.where(active, h_c * length * (T_p - T_nodes), 0.0)
    return p_node, face_powers(platen, s, p_node, owned & active)


def face_powers(body: ConductingBody, s: np.ndarray, p_node: np.ndarray, mine: np.ndarray):
    """The body's side of an exchange: minus the workpiece nodes' powers ``p_node`` (W/m) at
    surface coordinates ``s``, spread onto the surface nodes with the linear-interpolation
    weights (the transpose of reading the surface temperature at s); ``mine`` marks the nodes
    this rank counts (owned and in contact). Replicated on all ranks."""
    from mpi4py import MPI

    face_s = body.face_s
    j = np.clip(np.searchsorted(face_s, s), 1, face_s.size - 1)
    s0, s1 = face_s[j - 1], face_s[j]
    w = np.clip((s - s0) / (s1 - s0), 0.0, 1.0)
    face = np.zeros(face_s.size)
    np.add.at(face, j[mine] - 1, -p_node[mine] * (1.0 - w[mine]))
    np.add.at(face, j[mine], -p_node[mine] * w[mine])
    return body.comm.allreduce(face, op=MPI.SUM)
