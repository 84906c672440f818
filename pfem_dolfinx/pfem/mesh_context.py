"""Everything that lives on one mesh of a PFEM run, in one object dropped at the next remesh.

:class:`MeshContext` holds the mechanical step (:class:`~pfem_dolfinx.physics.mechanics.
MechanicsStep`), the heat step when heat is on, the Dirichlet-condition and contact bookkeeping
at the nodes (V blocks), the node maps to the particle order of the cloud the mesh was built
from, and the DG0 block of the cell variables. It knows nothing of scenes: what its solvers need
comes in a :class:`MeshSettings`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import numpy as np
from dolfinx import fem, la
from dolfinx import mesh as dmesh
from mpi4py import MPI

from pfem_dolfinx import materials
from pfem_dolfinx.fe.parallel import NodeMap, build_mesh, node_dofs, scatter_nodal
from pfem_dolfinx.fe.timing import Timers
from pfem_dolfinx.materials import MaterialState
from pfem_dolfinx.pfem.cell_layout import CellLayout
from pfem_dolfinx.physics.heat import HeatForms, HeatStep
from pfem_dolfinx.physics.mechanics import MechanicsForms, MechanicsStep
from pfem_dolfinx.units import TAYLOR_QUINNEY

__all__ = ["MeshContext", "MeshFactory", "MeshSettings", "error_estimate"]


def error_estimate(sigma_new, sigma_old, weights) -> float:
    """The local time error of a step (relative): the weighted mean relative change of the flow
    stress over the step, Σ w |σ_y − σ_y,n| / σ_y / Σ w (w: each cell's plastic power times its
    area).

    The stress update of a step works with the structure of the step before (ρ_i,n: the
    dislocation density is updated after the heat step, docs/model.md §5.5) and backward Euler
    takes the rate at the end of the step, so the flow stress a step uses lags the one it should
    have by about its change over one step: the error of the force is that change, first order
    in Δt. It is read where the work is done (plastic cells, weighted by their dissipation), on
    the cells of one mesh (no transfer noise, unlike a difference of the forces of successive
    remeshed steps). 0 when nothing flows (an elastic ramp: backward Euler is exact there).

    Args:
        sigma_new, sigma_old: Flow stress of each cell at the end and at the start of the step.
        weights: Plastic power × area of each cell (≥ 0).
    """
    sigma_new = np.asarray(sigma_new, dtype=float)
    w = np.asarray(weights, dtype=float)
    total = float(w.sum())
    if total <= 0.0:
        return 0.0
    rel = np.abs(sigma_new - np.asarray(sigma_old, dtype=float)) / np.maximum(sigma_new, 1e-300)
    return float(np.dot(w, rel)) / total


@dataclasses.dataclass(frozen=True)
class MeshSettings:
    """What the solvers of one mesh need from the scene.

    Attributes:
        alpha_s: Pressure-stabilization parameter α_s.
        max_iterations: Newton iterations allowed per mechanical solve.
        e_u: Relative increment tolerance on Δu.
        e_p: Relative increment tolerance on p.
        residual_guard: Residual reduction required with the increment test.
        contact_guard: The residual guard holds against the contact forces too (cutting).
        petsc_mechanics: Scene PETSc options of the mechanical solve (prefix ``pfem_mech_``).
        thermal: Whether the mesh carries a heat step.
        rho_c: Volumetric heat capacity ρ c of the workpiece (J m⁻³ K⁻¹).
        conductivity: Conductivity k of the workpiece (W m⁻¹ K⁻¹).
        petsc_heat: Scene PETSc options of the heat solve (prefix ``pfem_heat_``).
        T0_K: Initial (reference) temperature (K).
        thermal_expansion_per_K: α_th of the thermal strain (0: no thermal strain).
    """

    alpha_s: float
    max_iterations: int
    e_u: float
    e_p: float
    residual_guard: float
    petsc_mechanics: dict[str, Any]
    thermal: bool
    rho_c: float
    conductivity: float
    petsc_heat: dict[str, Any]
    T0_K: float
    thermal_expansion_per_K: float = 0.0
    contact_guard: bool = False


class MeshContext:
    """Everything that lives on one mesh; the whole object is dropped at the next remesh.

    Args:
        domain: The mesh of the converged configuration.
        model: Material model.
        state: Cell variables of ``domain``'s local cells.
        settings: What the mesh's solvers need from the scene.
        forms: Mechanical forms of the run (compiled once).
        heat_forms: Heat forms of the run, or None without heat.
        timers: Wall-time accounting of the run (the constitutive update is timed inside).
        p_nodal: Nodal pressure in particle order on rank 0 after a remesh, None at the start.
        T_nodal: Nodal temperature likewise.
    """

    def __init__(
        self,
        domain: dmesh.Mesh,
        model: materials.MaterialModel,
        state: MaterialState,
        *,
        settings: MeshSettings,
        forms: MechanicsForms,
        heat_forms: HeatForms | None,
        timers: Timers | None = None,
        p_nodal: np.ndarray | None = None,
        T_nodal: np.ndarray | None = None,
    ) -> None:
        self.domain = domain
        self.settings = settings
        tdim = domain.topology.dim
        domain.topology.create_connectivity(tdim - 1, tdim)
        self.step = MechanicsStep(
            domain,
            model,
            state,
            forms=forms,
            alpha_s=settings.alpha_s,
            petsc_options={
                "snes_max_it": settings.max_iterations,
                "snes_linesearch_type": "bt",  # backtracks from inadmissible (NaN) iterates
                **settings.petsc_mechanics,
            },
            e_u=settings.e_u,
            e_p=settings.e_p,
            residual_guard=settings.residual_guard,
            contact_guard=settings.contact_guard,
            timers=timers,
        )
        W, V = self.step.W, self.step.V
        # One scalar P1 space on this mesh for the nodal Functions that need one: the values of
        # the platen conditions, the heat step's temperature, its Robin data and boundary source
        # (each fem.functionspace builds a dofmap again; the remesh makes a new mesh each step).
        P1 = fem.functionspace(domain, ("Lagrange", 1))
        # Node-level (V block) bookkeeping for the platen conditions: block b, component c of V
        # is W dof v_map[2b + c] of W's subspace sub[c]; its value is entry block_vc[c][b] of
        # the P1 Function bc_values[c] (the P1 dof at the block's geometry node).
        self.sub = [W.sub(0).sub(c) for c in (0, 1)]
        self.bc_values = [fem.Function(P1) for _ in (0, 1)]
        v_map = np.asarray(self.step.v_map).reshape(-1, 2)
        self.block_w = [v_map[:, c].astype(np.int32) for c in (0, 1)]
        block_p1 = node_dofs(P1)[self.step.block_to_node]
        self.block_vc = [block_p1, block_p1]
        self.node_map_p = NodeMap.from_space(self.step.Q)
        # Nodal fields come from rank 0 (the particle cloud); every rank takes part in the copy.
        self.from_cloud = domain.comm.bcast(p_nodal is not None, root=0)
        if self.from_cloud:
            scatter_nodal(p_nodal, self.step.p_n, self.node_map_p)
        self.step.reject()  # the first iterate: Δu = 0, p = p_n
        self.probe = [fem.Function(V), fem.Function(V)]
        self.du = fem.Function(V, name="du")
        # nodal velocity of the last converged step (V blocks), the predictor of the next Δu
        self.velocity: np.ndarray | None = None
        # Boundary nodes (V blocks) and their boundary edges, for penalty contact.
        fdim = domain.topology.dim - 1
        facets = dmesh.exterior_facet_indices(domain.topology)
        self.boundary_edges = self.step.node_to_block(
            dmesh.entities_to_geometry(domain, fdim, facets)
        )
        self.boundary_blocks = np.unique(self.boundary_edges)
        self.boundary_facets = facets  # the mesh facet of each row of boundary_edges
        self._surface_sums: fem.Function | None = None  # boundary_surface's, made when asked
        self.tributary = fem.Function(V)  # component 0 holds the lengths (V's own ghosts)
        self.node_map_v = NodeMap.from_space(V)
        self.probe_forms = [self.step.probe_force(w) for w in self.probe]
        self.layout = CellLayout.of(model)
        self.cell_data = fem.Function(fem.functionspace(domain, ("DG", 0, (self.layout.width,))))
        dg0 = fem.functionspace(domain, ("DG", 0))
        self.cells_out = [fem.Function(dg0, name=name) for name in self.layout.output]
        self.heat: HeatStep | None = None
        self.source: fem.Function | None = None
        self.heat_in: fem.Function | None = None
        if settings.thermal:
            self.source = fem.Function(dg0, name="Q")
            if heat_forms is not None and heat_forms.q_in is not None:
                self.heat_in = fem.Function(P1)
            self.robin: tuple[fem.Function, fem.Function] | None = None
            if heat_forms is not None and heat_forms.robin:
                self.robin = (fem.Function(P1, name="beta"), fem.Function(P1, name="T_far"))
            self.heat = HeatStep(
                domain,
                rho_c=settings.rho_c,
                k=settings.conductivity,
                T0_K=settings.T0_K,
                source=self.source,
                boundary_source=self.heat_in,
                forms=heat_forms,
                petsc_options=settings.petsc_heat,
                robin=self.robin,
                space=P1,
            )
            # V block -> temperature dof (through the geometry node of each)
            self.block_to_T = self.heat.node_to_dof[self.step.block_to_node]
            self.node_map_T = NodeMap.from_space(self.heat.space)
            if self.from_cloud:
                scatter_nodal(T_nodal, self.heat.T_n, self.node_map_T)
                self.heat.restore()
            # Q dof -> temperature dof (both P1, through the geometry node of each)
            self.q_to_T = self.heat.node_to_dof[self.step.q_nodes()]
            if settings.thermal_expansion_per_K > 0.0:
                self.step.theta_v.x.array[:] = (3.0 * settings.thermal_expansion_per_K
                                                * (self.heat.T_n.x.array[self.q_to_T]
                                                   - settings.T0_K))  # fmt: skip

    def set_velocity(self, v_nodal: np.ndarray | None) -> None:
        """Nodal velocities (particle order, rank 0; None elsewhere) as the Δu predictor."""
        scatter_nodal(v_nodal, self.du, self.node_map_v)
        self.velocity = self.du.x.array.reshape(-1, 2).copy()

    def begin_attempt(self) -> None:
        """The temperature of the attempt's return map: the converged T_n per cell, or T₀
        without heat (the mechanical Newton problem of a step is at fixed temperature)."""
        T = self.heat.cell_temperature(new=False) if self.heat is not None else self.settings.T0_K
        self.step.set_temperature(T)

    def stress_is_finite(self) -> bool:
        """Whether the stress of the current iterate is finite at every cell of this rank."""
        return bool(np.all(np.isfinite(self.step.state.tau_dev)))

    def smallest_area_ratio(self) -> float:
        """min over cells of det(I + ∇Δu), the cell's area at the end of the step over its area
        at the start (P1: exact), all ranks."""
        n_owned = self.domain.topology.index_map(self.domain.topology.dim).size_local
        f = self.step.cell_gradients()[:n_owned] + np.eye(2)
        det = f[:, 0, 0] * f[:, 1, 1] - f[:, 0, 1] * f[:, 1, 0]
        local = float(det.min()) if det.size else 1.0
        return self.domain.comm.allreduce(local, op=MPI.MIN)

    def commit(self, bodies: Any = ()) -> None:
        """Accept the converged step: the heat of this mesh and of the conducting ``bodies``, then
        the mechanics (structure update with the new cell temperatures, p_n, mesh moved by Δu),
        then, with thermal expansion, the thermal strain of the step's temperature change
        (:meth:`MechanicsStep.add_thermal_strain`)."""
        T_new = None
        alpha = self.settings.thermal_expansion_per_K
        if self.heat is not None:
            T_new = self.heat.cell_temperature(new=True)
            if alpha > 0.0:
                T_q = (self.heat.T_n.x.array[self.q_to_T], self.heat.T.x.array[self.q_to_T])
            self.heat.accept()
        for body in bodies:
            body.heat.accept()
        self.step.accept(structure_T_K=T_new)
        if self.heat is not None and alpha > 0.0:
            self.step.add_thermal_strain(*T_q, alpha, self.settings.T0_K)

    def time_error(self) -> float:
        """The step's local time error, all ranks (:func:`error_estimate` on the owned cells,
        from the converged iterate and the step's start)."""
        n = self.domain.topology.index_map(self.domain.topology.dim).size_local
        new, old = self.step.state, self.step.state_n
        w = new.plastic_power[:n] * self.cell_areas()[:n]
        rel = error_estimate(new.sigma_y[:n], old.sigma_y[:n], w) * float(w.sum())
        total = self.domain.comm.allreduce(np.array([rel, float(w.sum())]), op=MPI.SUM)
        return float(total[0] / total[1]) if total[1] > 0.0 else 0.0

    def plastic_power(self) -> float:
        """∫ dev τ : d_p dA of the converged step over the mesh (W per m depth), all ranks; the
        cell areas at the current geometry, owned cells only."""
        n_owned = self.domain.topology.index_map(self.domain.topology.dim).size_local
        local = float(
            np.dot(self.step.state_n.plastic_power[:n_owned], self.cell_areas()[:n_owned])
        )
        return self.domain.comm.allreduce(local, op=MPI.SUM)

    def predict(self, dt: float) -> None:
        """First Newton iterate Δu = v dt (the last step's velocity), p = p_n."""
        self.step.reject()
        if self.velocity is not None:
            self.step.w.x.array[np.asarray(self.step.v_map)] = (dt * self.velocity).ravel()

    def keep_velocity(self, dt: float) -> None:
        """Store the converged Δu / dt (call before the step is accepted)."""
        self.velocity = self.node_increment() / dt
        self.du.x.array[:] = self.velocity.ravel()

    def solve_heat_at_end(self, solve: Callable[[], Any]) -> Any:
        """Run ``solve`` (the heat step of the attempt) on the configuration of t_{n+1}
        (docs/model.md §5),
        where the plastic power (per current volume) lives, with the source 0.9 dev τ : d_p of the
        current iterate; the mesh moves for good only when the step is accepted, so the positions
        come back afterwards. Returns what ``solve`` returns."""
        step = self.step
        self.source.x.array[:] = TAYLOR_QUINNEY * step.state.plastic_power
        x_n = self.domain.geometry.x.copy()
        self.domain.geometry.x[:, :2] += step.displacement_increment()
        try:
            return solve()
        finally:
            self.domain.geometry.x[:] = x_n

    def restore(self, bodies: Any = ()) -> None:
        """Back to the last converged state: Δu guess, p, the heat of this mesh and of the
        conducting ``bodies``."""
        self.step.reject()
        if self.heat is not None:
            self.heat.restore()
        for body in bodies:
            body.heat.restore()

    def dirichlet(self, blocks: np.ndarray, comp: int, values: Any) -> fem.DirichletBC:
        """Δu_comp = values on the nodes ``blocks`` (V block indices).

        The values go into one preallocated Function per component (a Function per step would
        create vectors and scatterers, i.e. MPI communicators, at every step).
        """
        g = self.bc_values[comp]
        vc = self.block_vc[comp][blocks]
        g.x.array[vc] = values
        dofs = [self.block_w[comp][blocks], vc]
        return fem.dirichletbc(g, dofs, self.sub[comp])

    def tributary_lengths(self) -> np.ndarray:
        """Half the length of the adjacent boundary edges at each boundary block (current
        geometry), summed over ranks (an edge owned by one rank, its end node by another)."""
        x = self.positions()
        e = self.boundary_edges
        half = 0.5 * np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
        f = self.tributary
        f.x.array[:] = 0.0
        lengths = f.x.array.reshape(-1, 2)[:, 0]  # a view
        np.add.at(lengths, e[:, 0], half)
        np.add.at(lengths, e[:, 1], half)
        f.x.scatter_reverse(la.InsertMode.add)
        f.x.scatter_forward()
        return f.x.array.reshape(-1, 2)[self.boundary_blocks, 0].copy()

    def boundary_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """Temperature (K) and flow stress (Pa) at each boundary block, for a friction law that
        reads them (docs/contact.md, "Friction laws"): the converged T_n at the node (T₀ without
        heat), and the converged σ_y of the cells of the node's boundary edges, averaged with the
        edges' half lengths (the weights of its tributary length; summed over ranks like it).
        Both are the values of the start of the step, constants of its Newton iterations."""
        x = self.positions()
        e = self.boundary_edges
        half = 0.5 * np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
        f2c = self.domain.topology.connectivity(self.domain.topology.dim - 1,
                                                self.domain.topology.dim)  # fmt: skip
        cells = f2c.array[f2c.offsets[self.boundary_facets]]  # an exterior facet has one cell
        weighted = half * self.step.state_n.sigma_y[cells]
        if self._surface_sums is None:
            self._surface_sums = fem.Function(self.step.V)
        f = self._surface_sums
        f.x.array[:] = 0.0
        pair = f.x.array.reshape(-1, 2)  # a view: (Σ ½L σ_y, Σ ½L) per block
        for col, value in ((0, weighted), (1, half)):
            np.add.at(pair[:, col], e[:, 0], value)
            np.add.at(pair[:, col], e[:, 1], value)
        f.x.scatter_reverse(la.InsertMode.add)
        f.x.scatter_forward()
        sums = f.x.array.reshape(-1, 2)[self.boundary_blocks]
        flow = sums[:, 0] / np.maximum(sums[:, 1], 1e-300)
        if self.heat is None:
            T = np.full(self.boundary_blocks.size, self.settings.T0_K)
        else:
            T = self.heat.T_n.x.array[self.block_to_T[self.boundary_blocks]].copy()
        return T, flow

    def positions(self) -> np.ndarray:
        """Current node positions at the V blocks, shape (n_blocks, 2)."""
        return self.step.V.tabulate_dof_coordinates()[:, :2]

    def node_increment(self) -> np.ndarray:
        """Current Δu iterate at the V blocks, shape (n_blocks, 2)."""
        return self.step.w.x.array[np.asarray(self.step.v_map)].reshape(-1, 2)

    def set_node_increment(self, blocks: np.ndarray, du: np.ndarray) -> None:
        """Set the Δu iterate (n, 2) of the V blocks ``blocks`` (owned or ghost, consistently
        on every rank that holds them)."""
        self.step.w.x.array[np.asarray(self.step.v_map).reshape(-1, 2)[blocks]] = du

    def output_functions(self) -> list[fem.Function]:
        """Converged fields for the field series: p and T (nodal), cell variables (DG0)."""
        dofs = self.cells_out[0].function_space.dofmap.list[: self.step.n_cells, 0]
        state = self.step.state_n
        for f, name in zip(self.cells_out, self.layout.output, strict=True):
            f.x.array[dofs] = getattr(state, name)
        out = [self.step.p_n] + ([self.heat.T_n] if self.heat is not None else [])
        return out + self.cells_out

    def destroy(self) -> None:
        """Destroy this mesh's PETSc solvers on every rank at once (before dropping it)."""
        self.step.destroy()
        if self.heat is not None:
            self.heat.destroy()

    def fill_cell_data(self) -> fem.Function:
        """The converged cell variables in the DG0 block function (for transfer and output)."""
        dofs = self.cell_data.function_space.dofmap.list[: self.step.n_cells, 0]
        self.cell_data.x.array.reshape(-1, self.layout.width)[dofs] = self.layout.pack(
            self.step.state_n)  # fmt: skip
        return self.cell_data

    def cell_areas(self) -> np.ndarray:
        """|cell area| at the current geometry, per local cell (owned, then ghosts)."""
        return np.abs(self.step.cell_signed_areas())

    def stored_heat(self) -> float:
        """∫ ρc (T_n − T₀) dA over the mesh (J per unit depth), all ranks."""
        rho_c = float(self.heat.constants["rho_c"].value)
        return self.heat.enthalpy() - rho_c * self.settings.T0_K * self.step.area()

    def cell_state(self) -> MaterialState:
        """The cell variables held by the DG0 block function, as a state of this mesh's cells."""
        dofs = self.cell_data.function_space.dofmap.list[: self.step.n_cells, 0]
        return self.layout.unpack(self.cell_data.x.array.reshape(-1, self.layout.width)[dofs])


@dataclasses.dataclass(frozen=True)
class MeshFactory:
    """Builds the context of every new mesh of a run: the first one and a restart's from a
    particle cloud (:meth:`from_cloud`), a remesh's from its transferred fields (the call, by
    :func:`~pfem_dolfinx.pfem.workpiece.remesh_workpiece`).

    Attributes:
        model: Material model.
        settings: What the mesh's solvers need from the scene.
        forms: Mechanical forms of the run (compiled once).
        heat_forms: Heat forms of the run, or None without heat.
        timers: Wall-time accounting of the run.
    """

    model: materials.MaterialModel
    settings: MeshSettings
    forms: MechanicsForms
    heat_forms: HeatForms | None
    timers: Timers | None = None

    @property
    def layout(self) -> CellLayout:
        """The cell-variable layout of the model's states (the DG0 block of every mesh)."""
        return CellLayout.of(self.model)

    def __call__(
        self,
        domain: dmesh.Mesh,
        state: MaterialState,
        p_nodal: np.ndarray | None = None,
        T_nodal: np.ndarray | None = None,
    ) -> MeshContext:
        """The context of a new mesh ``domain`` with its cell variables and nodal p, T in the
        particle order of rank 0."""
        return MeshContext(
            domain, self.model, state, settings=self.settings, forms=self.forms,
            heat_forms=self.heat_forms, timers=self.timers, p_nodal=p_nodal, T_nodal=T_nodal,
        )  # fmt: skip

    def from_cloud(
        self,
        comm: MPI.Comm,
        cloud: Any,
        cells: np.ndarray | None,
        state: Callable[[dmesh.Mesh], MaterialState],
        *,
        fields: bool,
    ) -> MeshContext:
        """The mesh of a particle cloud and its triangles (rank 0; None elsewhere), the cell
        variables from ``state(domain)``; with ``fields`` the cloud's nodal p, T (with heat)
        and velocity (when it has one) go onto it."""
        root = comm.rank == 0
        domain = build_mesh(comm, cloud.x if root else None, cells)
        cell_state = state(domain)
        if not fields:
            return self(domain, cell_state)
        T = (cloud.fields["T"] if root else None) if self.settings.thermal else None
        mesh = self(domain, cell_state, cloud.fields["p"] if root else None, T)
        if comm.bcast(root and "v" in cloud.fields, root=0):
            mesh.set_velocity(cloud.fields["v"] if root else None)
        return mesh
