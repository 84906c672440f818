"""The thermo-elastic cutting tool (``tool.model = "thermoelastic"``, docs/tool.md).

The tool's gmsh mesh (:func:`pfem_dolfinx.contact.tool_mesh.tool_mesh`, the mesh that already
conducts its heat) becomes a linear thermo-elastic body in plane strain, in its own frame (the
tool's position at t = 0; the workpiece sees it translated by v t):

    ∫ σ(u) : ε(w) dA = ∫ β (T − T₀) tr ε(w) dA + Σ_j f_j · w(x_j),
    σ(u) = λ tr ε(u) 1 + 2 μ ε(u),   β = (3λ + 2μ) α_th,

held (u = 0) on its back and top faces (``HELD_SIDE``, where the tool holder clamps it), loaded
by the reactions of the workpiece's contact forces on its contact side and by its own temperature
(the conducting body's T). The stiffness does not change (small strain, fixed mesh), so it is
assembled and factorized once per run; a step costs one assembly of the load and one
back-substitution.

Coupling (our choice, docs/tool.md): the workpiece contacts the tool surface displaced by the
tool's deflection of the last converged step (:class:`DeflectedTool`: the rigid signed distance
less n · u_s, u_s the surface displacement interpolated along the surface coordinate, the rigid
normal kept), and after each converged step the tool is solved with that step's contact forces
(:meth:`ElasticTool.solve`). A node-to-surface contact against a surface that moves by the
tool's µm deflections, lagged by one step of ~0.1 µs, instead of a two-body (mortar) Newton
problem: the tool is three times stiffer than the workpiece and its deflection changes over
hundreds of steps, so the lag is far below the penalty's own overclosure.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem import petsc as fem_petsc
from mpi4py import MPI
from petsc4py import PETSc

from pfem_dolfinx.contact.conduction import surface_nodes

__all__ = ["DeflectedTool", "ElasticTool", "plane_strain_stress_figures"]

TOOL_PREFIX = "pfem_tool_"


def plane_strain_stress_figures(sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Von Mises stress and largest principal stress of plane-strain stresses
    ``[σ_xx, σ_yy, σ_zz, σ_xy]`` (n, 4); σ_zz is a principal stress."""
    sxx, syy, szz, sxy = sigma.T
    vm = np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3.0 * sxy**2)
    in_plane = 0.5 * (sxx + syy) + np.sqrt(0.25 * (sxx - syy) ** 2 + sxy**2)
    return vm, np.maximum(in_plane, szz)


class ElasticTool:
    """The tool as a linear thermo-elastic body (module docstring).

    Args:
        mesh: The tool's mesh (in its t = 0 position).
        held_facets: Facets where u = 0.
        surface_facets: Facets of the contact side.
        surface_coordinate: ``points (n, 2) -> s (n,)`` along the contact side (t = 0 frame).
        E, nu: Young's modulus (Pa) and Poisson's ratio.
        alpha: Linear thermal expansion coefficient (1/K).
        T0_K: Stress-free temperature (K).
        temperature: The tool's temperature (a P1 Function on ``mesh``), or None.
        petsc_options: PETSc options (prefix ``pfem_tool_``; default one MUMPS LU, reused).
    """

    def __init__(
        self,
        mesh,
        *,
        held_facets: np.ndarray,
        surface_facets: np.ndarray,
        surface_coordinate,
        E: float,
        nu: float,
        alpha: float,
        T0_K: float,
        temperature: fem.Function | None = None,
        petsc_options: dict | None = None,
    ) -> None:
        self.mesh = mesh
        self.comm = mesh.comm
        self.surface_coordinate = surface_coordinate
        tdim = mesh.topology.dim
        mesh.topology.create_connectivity(tdim - 1, tdim)
        V = fem.functionspace(mesh, ("Lagrange", 1, (2,)))
        self.V = V
        self.u = fem.Function(V, name="tool_displacement")
        lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
        mu = E / (2.0 * (1.0 + nu))
        beta = (3.0 * lam + 2.0 * mu) * alpha
        u, w = ufl.TrialFunction(V), ufl.TestFunction(V)

        def eps(v):
            return ufl.sym(ufl.grad(v))

        dT = (temperature - T0_K) if temperature is not None else fem.Constant(mesh, 0.0)
        a = ufl.inner(lam * ufl.tr(eps(u)) * ufl.Identity(2) + 2.0 * mu * eps(u), eps(w)) * ufl.dx
        L = beta * dT * ufl.tr(eps(w)) * ufl.dx
        self._a, self._L = fem.form(a), fem.form(L)
        held = fem.locate_dofs_topological(V, tdim - 1, held_facets)
        self._bcs = [fem.dirichletbc(np.zeros(2), held, V)]
        self._A = fem_petsc.assemble_matrix(self._a, bcs=self._bcs)
        self._A.assemble()
        self._b = fem_petsc.create_vector(V)
        ksp = PETSc.KSP().create(self.comm)
        ksp.setOperators(self._A)
        ksp.setOptionsPrefix(TOOL_PREFIX)
        opts = PETSc.Options()
        defaults = {"ksp_type": "preonly", "pc_type": "lu",
                    "pc_factor_mat_solver_type": "mumps"}  # fmt: skip
        for key, value in {**defaults, **(petsc_options or {})}.items():
            opts[f"{TOOL_PREFIX}{key}"] = value
        ksp.setFromOptions()
        self._ksp = ksp
        self.face_s, self._local, self._local_pos, self._owned = surface_nodes(
            V, surface_facets, surface_coordinate
        )
        self.surface_u = np.zeros((self.face_s.size, 2))  # replicated, ordered by face_s
        # cell stresses [σ_xx, σ_yy, σ_zz, σ_xy] at the centroids (constant on P1)
        e = eps(self.u)
        th = beta * dT
        sig = [lam * ufl.tr(e) + 2.0 * mu * e[0, 0] - th, lam * ufl.tr(e) + 2.0 * mu * e[1, 1] - th,
               lam * ufl.tr(e) - th, 2.0 * mu * e[0, 1]]  # fmt: skip
        S = fem.functionspace(mesh, ("DG", 0, (4,)))
        self.stress = fem.Function(S, name="tool_stress")
        self._stress_expr = fem.Expression(ufl.as_vector(sig), S.element.interpolation_points)
        self._temperature = temperature
        self.T0 = T0_K
        n_cells = mesh.topology.index_map(tdim).size_local
        self._n_owned_cells = n_cells
        self._solve_stress()

    def solve(self, s: np.ndarray, force: np.ndarray, mine: np.ndarray) -> None:
        """Deflection under the workpiece's contact forces ``force`` (n, 2; on the workpiece,
        N per m depth) at surface coordinates ``s``, and the current temperature. ``mine``: the
        nodes this rank counts (owned). The reactions −force are spread onto the surface nodes
        with the linear-interpolation weights (the transpose of :meth:`surface_displacement_at`,
        so the tool's work on the workpiece is the workpiece's on the tool)."""
        face = np.zeros((self.face_s.size, 2))
        if self.face_s.size:
            j = np.clip(np.searchsorted(self.face_s, s), 1, self.face_s.size - 1)
            s0, s1 = self.face_s[j - 1], self.face_s[j]
            wt = np.clip((s - s0) / (s1 - s0), 0.0, 1.0)[:, None]
            np.add.at(face, j[mine] - 1, -force[mine] * (1.0 - wt[mine]))
            np.add.at(face, j[mine], -force[mine] * wt[mine])
        face = self.comm.allreduce(face, op=MPI.SUM)
        b = self._b
        with b.localForm() as loc:
            loc.set(0.0)
        fem_petsc.assemble_vector(b, self._L)
        fem_petsc.apply_lifting(b, [self._a], bcs=[self._bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        arr = b.getArray()
        own = self._owned
        rows = self._local[own]
        arr.reshape(-1, 2)[rows] += face[self._local_pos[own]]
        b.setArray(arr)
        fem_petsc.set_bc(b, self._bcs)
        self._ksp.solve(b, self.u.x.petsc_vec)
        self.u.x.scatter_forward()
        self._solve_stress()

    def _solve_stress(self) -> None:
        self.stress.interpolate(self._stress_expr)
        out = np.zeros((self.face_s.size, 2))
        own = self._owned
        out[self._local_pos[own]] = self.u.x.array.reshape(-1, 2)[self._local[own]]
        self.surface_u = self.comm.allreduce(out, op=MPI.SUM)

    def surface_displacement_at(self, s: np.ndarray) -> np.ndarray:
        """The tool surface's displacement (n, 2) at surface coordinates ``s`` (linear along the
        surface, constant beyond its ends)."""
        if self.face_s.size == 0:
            return np.zeros((np.size(s), 2))
        return np.column_stack([np.interp(s, self.face_s, self.surface_u[:, c]) for c in (0, 1)])

    def figures(self, s_edge: float) -> dict[str, float]:
        """Largest von Mises and principal stress (Pa) over the tool's cells, the displacement
        magnitude of the surface at the cutting edge (``s_edge``, m) and the hottest node (K),
        all ranks."""
        n = self._n_owned_cells
        sigma = self.stress.x.array.reshape(-1, 4)[:n]
        vm, principal = plane_strain_stress_figures(sigma)
        edge = float(np.linalg.norm(self.surface_displacement_at(np.array([s_edge]))[0]))
        T = self._temperature.x.array if self._temperature is not None else np.array([self.T0])
        local = np.array([vm.max(initial=0.0), principal.max(initial=-np.inf),
                          T.max(initial=-np.inf)])  # fmt: skip
        top = np.empty_like(local)
        self.comm.Allreduce(local, top, op=MPI.MAX)  # one reduction per step
        return {
            "tool_max_von_mises_Pa": float(top[0]),
            "tool_max_principal_Pa": float(top[1]),
            "tool_edge_displacement_m": edge,
            "tool_max_temperature_K": float(top[2]),
        }

    def destroy(self) -> None:
        self._ksp.destroy()
        self._A.destroy()
        self._b.destroy()


class DeflectedTool:
    """The rigid tool's surface moved by the elastic tool's deflection (module docstring): what
    the workpiece's contact sees. Same interface as the rigid tool for contact and remeshing."""

    def __init__(self, tool, elastic: ElasticTool) -> None:
        self.tool = tool
        self.elastic = elastic
        self.velocity = tool.velocity

    def offset(self, t: float) -> np.ndarray:
        return self.tool.offset(t)

    def signed_distance(self, x: np.ndarray, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        gap, normal = self.tool.signed_distance(x, t)
        if len(gap) == 0:
            return gap, normal
        s = self.elastic.surface_coordinate(np.asarray(x).reshape(-1, 2) - self.tool.offset(t))
        u = self.elastic.surface_displacement_at(s)
        return gap - np.einsum("ij,ij->i", normal, u), normal

    def edge_beyond_chords(self, a: np.ndarray, b: np.ndarray, t: float = 0.0):
        """The rigid tool's (the deflection, micrometres, is far below the reach that splits a
        chord: :meth:`CuttingTool.edge_beyond_chords`)."""
        return self.tool.edge_beyond_chords(a, b, t)
