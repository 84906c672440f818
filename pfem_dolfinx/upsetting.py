"""Driver of the ``upsetting`` scene kind: plane-strain compression of a block between platens.

The PFEM loop of SPEC §5 and §7 on the simplest large-deformation problem with a closed-form
reference. The right half of the block is modelled (x ≥ 0, symmetry u_x = 0 on x = 0); the bottom
platen stays at y = 0 and the top one moves down at the relative speed v.

Per step:

1. platen contact by boundary conditions on the nodes at (or beyond) a platen plane: Δu_y brings
   them onto the platen at t_{n+1}; with ``sticking`` also Δu_x = 0. A free side that folds onto a
   platen is caught at the next step, when its nodes reach the platen plane;
2. mechanics (:class:`~pfem_dolfinx.mechanics.MechanicsStep`) at the temperature of t_n, then heat
   with the plastic heating 0.9 dev τ : d_p and adiabatic boundaries, on the configuration of
   t_{n+1}, when ``physics.thermal``, then the (ρ_i, c_v) update at the new temperature
   (SPEC §5); cut-back on failure;
3. every ``remesh.every_steps`` steps (``physics.remeshing``): the nodes become the particles
   (positions and nodal p, T copied by id), :func:`pfem_dolfinx.remesh.remesh` (insertion driven by
   the plastic power, removal, smoothing, reconnection with the previous boundary; the nodes on the
   platens are protected), a new mesh, and the cell variables go over with
   :func:`pfem_dolfinx.transfer.transfer_cell_data` (unchanged cells bit for bit).

Outputs (SPEC §8): ``Fc_N`` is the force of the block on the top platen along the platen motion
(positive in compression, both halves, times the depth), ``Ff_N`` the tangential force on it and
``tool_travel_m`` the platen travel. Extra columns: ``height_m``, ``width_m`` (largest x, doubled),
``contact_width_m`` (width of the contact with the top platen), ``eps_p_mean``, ``area_rel``
(area relative to the initial block, minus one: it includes the physical elastic compaction
p/κ, which reaches several 0.1 % under the GPa pressures of sticking platens), ``mass_rel``
(the same for the unloaded area ∫ exp(−p/κ) dA, i.e. the mass error) and ``area_change_rel``
(the part caused by remeshing, accumulated). The summary adds the
smallest cell area met during the run (``min_cell_area_m2``, > 0: no inverted element) and the
final area change from the initial block, physical compressibility included
(``area_final_rel``).

Energy ledger (summary, J, both halves times the depth; docs/thermal.md): ``plastic_work_J`` =
Σ_steps Σ_cells (dev τ : d_p) |cell| Δt with the cells at the converged configuration of each step
(the plastic power is per current volume); ``friction_work_J`` = Σ friction power Δt with
Coulomb platens through contact (0 with boundary-condition platens); ``heat_generated_J`` =
0.9 W_p + W_f when thermal; ``heat_stored_workpiece_J`` = ∫ ρc (T − T₀) dA at the end;
``heat_stored_tool_J`` = the platens' effusivity share of W_f; ``energy_residual_rel`` =
(generated − stored in block and platens) / generated. The heat step is solved on the
configuration of t_{n+1} (SPEC §5), where the work is counted, so with adiabatic boundaries one
step closes the ledger to solver precision; what remains is the change of ∫ ρc (T − T₀) dA by the
area change of the step (elastic compaction, ρc is per current volume) and the nodal transfer of
T at a remesh (inserted particles interpolate, removed ones take their heat with them), reported
as ``remesh_heat_change_J`` (signed sum of the jumps) and ``remesh_heat_change_abs_J``. With heat
on, the summary also gives the smallest and the mean nodal temperature (``min_temperature_C``,
``mean_temperature_C``).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import numpy as np
from dolfinx import fem, io
from mpi4py import MPI

from pfem_dolfinx import materials, post
from pfem_dolfinx import remesh as rm
from pfem_dolfinx import transfer as tr
from pfem_dolfinx.contact import ContactParameters, NodalContact
from pfem_dolfinx.errors import RunFailed
from pfem_dolfinx.mechanics import MechanicsForms
from pfem_dolfinx.output import RunOutput
from pfem_dolfinx.pfem_core import (
    ZERO_C_IN_K,
    ContactSolve,
    MeshContext,
    build_mesh,
    energy_ledger,
    gather_cells,
    initial_cloud,
    material_for,
    release,
    remesh_workpiece,
    solve_contact,
    solve_heat_with_bodies,
    unpack_state,
)
from pfem_dolfinx.progress import Progress
from pfem_dolfinx.scene import Scene
from pfem_dolfinx.stepping import StepFailed, StepResult, march
from pfem_dolfinx.thermal import HeatForms
from pfem_dolfinx.thermal_contact import ConductingBody, conducting_platen
from pfem_dolfinx.timing import Timers
from pfem_dolfinx.tool import Platen

__all__ = ["extra_columns", "initial_cloud", "material_for", "run"]

log = logging.getLogger("pfem_dolfinx")

_EASY_ITERATIONS = 6  # a step this easy lets Δt grow back (after a cut-back)
_CONTACT_PASSES = 8  # re-solves of one step while nodes join the platen contact


def extra_columns(scene: Scene) -> tuple[str, ...]:
    """forces.csv columns after the SPEC §8 ones."""
    return (
        "height_m",
        "width_m",
        "contact_width_m",
        "eps_p_mean",
        "area_rel",
        "mass_rel",
        "area_change_rel",
    )


def run(scene: Scene, output: RunOutput) -> dict[str, Any]:
    """Run an ``upsetting`` scene; rows go to ``output``; returns the summary values."""
    comm = output.comm
    root = comm.rank == 0
    wp, ld = scene.workpiece, scene.loading
    b_half, h0, depth, v = wp.width_m / 2, wp.height_m, wp.depth_m, ld.speed_m_per_s
    size = scene.mesh.size_m
    model = material_for(scene)
    T0 = scene.initial.temperature_C + ZERO_C_IN_K
    end = ld.reduction * h0 / v
    params = rm.RemeshParameters(
        mode=scene.remesh.mode,
        h0=size,
        insert_factor=scene.remesh.insert_factor,
        remove_factor=scene.remesh.remove_factor,
        h_min_factor=scene.remesh.min_size_factor,
    )
    tol = 1e-6 * size
    timers = Timers()
    cloud, cells = initial_cloud(b_half, h0, size)
    forms = MechanicsForms(comm, stabilization=scene.physics.stabilization)
    friction_heat = (not isinstance(ld.friction, str)) and float(ld.friction) > 0.0
    conducting = scene.physics.tool_conduction  # validated: thermal and penalty contact
    heat_forms = (
        HeatForms(
            comm,
            source=True,
            flux=False,
            boundary_source=friction_heat or conducting,
            robin=conducting,
        )
        if scene.physics.thermal
        else None
    )
    m = scene.material
    e_work = math.sqrt(m.conductivity_W_per_mK * m.density_kg_per_m3 * m.specific_heat_J_per_kgK)
    e_platen = math.sqrt(
        ld.platen_conductivity_W_per_mK * ld.platen_density_kg_per_m3
        * ld.platen_specific_heat_J_per_kgK
    )  # fmt: skip
    # SPEC §6: the friction heat is split by effusivity, unless the platens conduct: then it all
    # enters the block and the contact conductance carries the platens' part across
    to_workpiece = 1.0 if conducting else e_work / (e_work + e_platen)
    platens_heat: dict[str, ConductingBody] = {}
    if conducting:
        reach = 1.5 * b_half / (1.0 - ld.reduction)  # wider than the final contact
        for name, face, top in (("top", h0, True), ("bottom", 0.0, False)):
            platens_heat[name] = conducting_platen(
                comm,
                x_range=(0.0, reach),
                face_y=face,
                thickness=ld.platen_thickness_m,
                top=top,
                size=size,
                rho_c=ld.platen_density_kg_per_m3 * ld.platen_specific_heat_J_per_kgK,
                k=ld.platen_conductivity_W_per_mK,
                T0_K=T0,
                petsc_options=scene.solver.petsc_heat,
            )
    domain = build_mesh(comm, cloud.x, cells)
    n_cells = domain.topology.index_map(domain.topology.dim).size_local
    state0 = model.initial_state((n_cells,), T0)
    run_ctx: dict[str, Any] = {
        "mesh": MeshContext(
            scene,
            model,
            domain,
            state0,
            p_nodal=None,
            T_nodal=None,
            T0_K=T0,
            forms=forms,
            heat_forms=heat_forms,
        ),
        "forms": forms,
        "heat_forms": heat_forms,
        "cloud": cloud if root else None,
        "cells": cells if root else None,
        "t": 0.0,
        "area_change": 0.0,
        "remeshes": 0,
        "min_area": np.inf,
        "plastic_work": 0.0,
        "timers": timers,
        "friction_work": 0.0,
        "remesh_heat": [],
    }
    log.info(
        "upsetting: half block %.4g x %.4g m, %d particles, %s, %s, to %.0f %% reduction",
        b_half, h0, cloud.n, ld.friction, scene.material.model, 100 * ld.reduction,
    )  # fmt: skip

    def y_top(t: float) -> float:
        return h0 - v * t

    # Platens through penalty contact (physics.contact, or a Coulomb number for the friction)
    contact_mode = scene.physics.contact or not isinstance(ld.friction, str)
    if contact_mode:
        mu = 0.0 if isinstance(ld.friction, str) else float(ld.friction)
        young = 9.0 * model.kappa * model.mu / (3.0 * model.kappa + model.mu)
        cp = ContactParameters(
            ld.contact_penalty * young / size,
            friction=mu,
            slip_regularization_m_per_s=ld.slip_velocity_m_per_s,
        )
        platens = {
            "top": NodalContact(
                Platen(point=(0.0, h0), normal=(0.0, -1.0), velocity=(0.0, -v)), cp
            ),
            "bottom": NodalContact(Platen(point=(0.0, 0.0), normal=(0.0, 1.0)), cp),
        }

    def platen_bcs(
        mesh: MeshContext, top: np.ndarray, bottom: np.ndarray, t_next: float
    ) -> list[fem.DirichletBC]:
        """Dirichlet conditions of a step ending at t_next for the given contact node sets."""
        x = mesh.positions()
        platen = np.flatnonzero(top | bottom)
        target = np.where(top[platen], y_top(t_next), 0.0)
        bcs = [
            mesh.dirichlet(platen, 1, target - x[platen, 1]),
            mesh.dirichlet(np.flatnonzero(x[:, 0] <= tol), 0, 0.0),
        ]
        if ld.friction == "sticking":
            bcs.append(mesh.dirichlet(platen, 0, 0.0))
        for c, probe in enumerate(mesh.probe):
            probe.x.array[:] = 0.0
            probe.x.array.reshape(-1, 2)[top, c] = 1.0
        return bcs

    def solve_penalty(mesh: MeshContext, t: float, dt: float) -> int:
        """Solve the step with the platens as rigid bodies in penalty contact."""
        x = mesh.positions()
        bcs = [mesh.dirichlet(np.flatnonzero(x[:, 0] <= tol), 0, 0.0)]
        found = solve_contact(mesh, platens, bcs, t, dt, to_workpiece=to_workpiece)
        top = found.results["top"]
        run_ctx["top_force"] = found.force["top"]
        mask = np.zeros(x.shape[0], dtype=bool)
        mask[found.blocks[top.active & (top.normal_force > 0)]] = True
        run_ctx["top_nodes"] = mask
        run_ctx["friction_power"] = found.friction_power
        run_ctx["contact"] = found
        run_ctx["penetration"] = max(run_ctx.get("penetration", 0.0), found.penetration)
        return found.iterations

    def solve_with_contact(mesh: MeshContext, t: float, dt: float) -> int:
        """Solve the step; nodes that would cross a platen join the contact set and it re-solves.

        The contact set only grows within a step (platens compress the block), so the loop ends
        after at most a few passes; nodes land exactly on the platen: no volume is cut off.
        """
        x = mesh.positions()
        top = x[:, 1] >= y_top(t) - tol
        bottom = x[:, 1] <= tol
        its = 0
        for _ in range(_CONTACT_PASSES):
            mesh.step.build(platen_bcs(mesh, top, bottom, t + dt))
            its += mesh.step.solve(dt).iterations
            y_new = x[:, 1] + mesh.node_increment()[:, 1]
            new_top = ~top & (y_new > y_top(t + dt) + tol)
            new_bottom = ~bottom & (y_new < -tol)
            if not comm.allreduce(bool(new_top.any() or new_bottom.any()), op=MPI.LOR):
                run_ctx["top_nodes"] = top
                return its
            top |= new_top
            bottom |= new_bottom
        raise StepFailed(f"contact set still growing after {_CONTACT_PASSES} passes")

    history: list[dict[str, float]] = []

    def solve_heat_with_platens(mesh: MeshContext, dt: float) -> int:
        """Block and platens to the coupled solution through the contact conductance."""
        found: ContactSolve = run_ctx["contact"]
        s_face = {name: found.x_end[:, 0] for name in platens_heat}  # s = x along the faces
        return solve_heat_with_bodies(
            mesh, found, platens_heat, s_face, dt, h_c=ld.contact_conductance_W_per_m2K
        )

    def attempt(t: float, dt: float) -> StepResult:
        mesh: MeshContext = run_ctx["mesh"]
        mesh.begin_attempt(T0, timers)
        with timers("mechanics"):
            its = (solve_penalty if contact_mode else solve_with_contact)(mesh, t, dt)
        mesh.check_attempt(run_ctx, timers, folds=scene.physics.remeshing)
        if mesh.heat is not None:

            def heat() -> int:
                if platens_heat:
                    return solve_heat_with_platens(mesh, dt)
                return mesh.heat.solve(dt)

            with timers("heat"):
                its = max(its, mesh.solve_heat_at_end(heat))
        return StepResult(iterations=its)

    def restore() -> None:
        run_ctx["mesh"].restore(platens_heat.values())

    def accept(t: float, dt: float, result: StepResult) -> None:
        mesh: MeshContext = run_ctx["mesh"]
        step = mesh.step
        if contact_mode:  # the force of the block on the top platen: minus the contact force
            R = list(run_ctx["top_force"])
        else:  # the discrete reaction at the top-platen nodes (virtual work)
            R = [comm.allreduce(fem.assemble_scalar(f), op=MPI.SUM) for f in mesh.probe_forms]
        mesh.commit(platens_heat.values())
        if "top" in platens_heat:
            platens_heat["top"].translate(0.0, -v * dt)
        run_ctx["t"] = t
        # plastic work of the step on the converged configuration (owned cells only)
        run_ctx["plastic_work"] += 2.0 * depth * dt * mesh.plastic_power()
        run_ctx["friction_work"] += 2.0 * depth * dt * run_ctx.get("friction_power", 0.0)
        n_local = step.n_cells
        eps_sum = comm.allreduce(float(np.sum(step.state_n.eps_p[:n_local])), op=MPI.SUM)
        n_cells = comm.allreduce(n_local, op=MPI.SUM)
        gx = mesh.domain.geometry.x
        x_max = comm.allreduce(float(np.max(gx[:, 0])), op=MPI.MAX)
        top_x = mesh.positions()[run_ctx["top_nodes"], 0]
        contact = comm.allreduce(float(np.max(top_x, initial=0.0)), op=MPI.MAX)
        run_ctx["min_area"] = min(run_ctx["min_area"], mesh.step.min_cell_area())
        row = dict(
            time_s=t,
            tool_travel_m=v * t,
            Fc_N=-2.0 * R[1] * depth,
            Ff_N=-2.0 * R[0] * depth,
            particles=mesh.domain.geometry.index_map().size_global,
            newton_iterations=result.iterations,
            dt_s=dt,
            height_m=y_top(t),
            width_m=2.0 * x_max,
            contact_width_m=2.0 * contact,
            eps_p_mean=eps_sum / n_cells,
            area_rel=mesh.step.area() / (b_half * h0) - 1.0,
            mass_rel=mesh.step.mass_area() / (b_half * h0) - 1.0,
            area_change_rel=run_ctx["area_change"],
        )
        with timers("output"):
            output.add_row(**row)
            history.append(row)
            if writer is not None and len(history) % scene.output.fields_every == 0:
                writer.write_function(mesh.output_functions(), t)
        if scene.physics.remeshing and len(history) % scene.remesh.every_steps == 0:
            if end - t > 1e-12 * end:
                with timers("remesh_and_transfer"):
                    _remesh(run_ctx, scene, model, params, T0, y_top(t), tol)

    # VTK series (.pvd): every write carries its own mesh, so ParaView follows the remeshes.
    writer = (
        io.VTKFile(comm, output.fields_dir / "fields.pvd", "w") if scene.output.fields else None
    )
    bar = Progress(end)
    try:
        stats = march(
            end_time=end,
            dt=scene.time.motion_fraction * size / v,
            attempt=attempt,
            restore=restore,
            accept=accept,
            max_cutbacks=scene.time.max_cutbacks,
            growth=scene.time.growth,
            easy_iterations=_EASY_ITERATIONS,
            progress=bar.update,
        )
    except RunFailed:
        release(run_ctx, platens_heat.values())
        raise
    finally:
        bar.close()
        if writer is not None:
            writer.close()
    mesh = run_ctx["mesh"]
    state = mesh.step.state_n
    if scene.output.png:
        _picture(output, mesh, scene)
    summary: dict[str, Any] = {
        "Fc_mean_N": history[-1]["Fc_N"],
        "Ff_mean_N": history[-1]["Ff_N"],
        "steady_window_m": [history[-1]["tool_travel_m"]] * 2,
        "particles_mean": float(np.mean([r["particles"] for r in history])),
        "area_change_rel": run_ctx["area_change"],
        "area_final_rel": (mesh.step.area() - b_half * h0) / (b_half * h0),
        "mass_change_rel": history[-1]["mass_rel"],
        "min_cell_area_m2": run_ctx["min_area"],
        "max_penetration_m": run_ctx.get("penetration"),
        "remeshes": run_ctx["remeshes"],
        "cutbacks": stats.cutbacks,
        "max_rho_i_per_m2": comm.allreduce(float(np.max(state.rho_i, initial=0)), op=MPI.MAX),
        "max_plastic_strain_rate_per_s": comm.allreduce(
            float(np.max(state.eps_p_rate, initial=0)), op=MPI.MAX
        ),
    }
    tool_heat = (
        2.0 * depth * sum(p.stored_heat() for p in platens_heat.values()) if platens_heat else None
    )
    summary.update(energy_ledger(run_ctx, T0, 2.0 * depth, to_workpiece, tool_heat))
    # wall time per phase; "constitutive" is part of "mechanics", "remesh_rank0" of
    # "remesh_and_transfer"
    summary["time_breakdown_s"] = timers.as_dict()
    if mesh.heat is not None:
        summary["max_temperature_C"] = mesh.heat.max_temperature() - ZERO_C_IN_K
        T_owned = mesh.heat.T_n.x.array[: mesh.heat.space.dofmap.index_map.size_local]
        summary["min_temperature_C"] = (
            comm.allreduce(float(T_owned.min(initial=np.inf)), op=MPI.MIN) - ZERO_C_IN_K
        )
        n_nodes = comm.allreduce(T_owned.size, op=MPI.SUM)
        summary["mean_temperature_C"] = (
            comm.allreduce(float(T_owned.sum()), op=MPI.SUM) / n_nodes - ZERO_C_IN_K
        )
    release(run_ctx, platens_heat.values())
    return summary


def _picture(output: RunOutput, mesh: MeshContext, scene: Scene) -> None:
    """PNG of the final state: ε̄_p and ρ_i per cell, p per node (and T), on the deformed mesh."""
    x = tr.gather_positions(mesh.domain)
    rows = tr.gather_cell_data(mesh.fill_cell_data())
    p = tr.gather_nodal(mesh.step.p_n, mesh.node_map_p)
    T = tr.gather_nodal(mesh.heat.T_n, mesh.node_map_T) if mesh.heat is not None else None
    cells = gather_cells(mesh.domain)
    if output.comm.rank != 0:
        return
    state = unpack_state(rows)
    panels = [
        ("effective plastic strain", x, cells, state.eps_p),
        ("ρ_i (1/m²)", x, cells, state.rho_i),
        ("pressure p (Pa, + tension)", x, cells, p),
    ]
    if T is not None:
        panels.append(("temperature (°C)", x, cells, T - ZERO_C_IN_K))
    post.plot_fields(output.directory / "fields.png", panels, title=scene.case.description)


def _remesh(
    run_ctx: dict[str, Any],
    scene: Scene,
    model: materials.MaterialModel,
    params: rm.RemeshParameters,
    T0: float,
    top_y: float,
    tol: float,
) -> None:
    """Remesh the block; the nodes on the platens are protected."""

    def on_platen(x: np.ndarray) -> np.ndarray:
        return (x[:, 1] >= top_y - tol) | (x[:, 1] <= tol)

    remesh_workpiece(run_ctx, scene, model, params, T0, protect=on_platen)
