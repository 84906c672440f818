"""One PFEM analysis: initialize → (predict → solve → accept → remesh → output)* → finalize.

:class:`PfemAnalysis` is the time march every particle problem shares (upsetting, cutting, and
whatever is added next). A problem (:class:`~pfem_dolfinx.analysis.problem.PfemProblem`)
supplies only what is its own: the initial particles, the time span, the mechanical solve of a
step with its conditions and bodies, the heat exchange with conducting bodies, the forces, the
remeshing plan (target size, protected particles) and its stopping rule; its components
(:class:`~pfem_dolfinx.analysis.problem.Component`) give the extra columns of a row, the
summary extras, files and checkpoint state. The lifecycle owns the rest, the same for every
problem:

==============  =================================================================================
stage           what happens (function)
==============  =================================================================================
initialize      compile the forms once, build the first mesh or read a checkpoint (:meth:`run`)
predict         temperature of the return map; the first Newton iterate (:meth:`_attempt`)
solve           the problem's mechanics, the fold and finite-stress checks, the heat on the
                configuration of t_{n+1} and its ceiling (:func:`check_temperature`)
                (:meth:`_attempt`); a failure is cut back by the march
accept          commit heat and mechanics, the ledger, counters, motion limit (:meth:`_accept`)
remesh          every ``remesh.every_steps`` steps, or when the moved mesh needs it
                (``remesh.rebuild = "on-demand"``, :mod:`~pfem_dolfinx.pfem.rebuild`): the
                remesh-and-transfer cycle
                (:func:`~pfem_dolfinx.pfem.workpiece.remesh_workpiece`); a rescue remesh after
                repeated failures of one step (:meth:`_restore`)
output          the row of forces.csv, the field series, checkpoints (:meth:`_output`)
finalize        pictures, the summary (also of a failed run), solvers released (:meth:`run`)
==============  =================================================================================

Rules that are the same for every problem: Δt is halved on failure and grows back by
``time.growth`` after a step of at most :data:`EASY_ITERATIONS` Newton iterations (the heat
passes do not count: they measure the tool exchange, not the mechanical difficulty); the steady
means ``Fc_mean_N`` / ``Ff_mean_N`` and their 95 % half-widths come from
:func:`~pfem_dolfinx.analysis.measurements.steady_statistics` over the problem's window; a run
that stops early writes a partial summary with the means and maxima up to the stop.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import numpy as np
from dolfinx import io
from mpi4py import MPI

from pfem_dolfinx.analysis import checkpoints, measurements
from pfem_dolfinx.analysis.interrupt import Interrupt
from pfem_dolfinx.analysis.output import RunOutput
from pfem_dolfinx.analysis.problem import Component, PfemProblem, RemeshPlan, StepSolve
from pfem_dolfinx.analysis.progress import Progress
from pfem_dolfinx.analysis.stepping import (
    StepResult,
    error_limited_step,
    march,
    mean_edge,
    motion_ratio,
)
from pfem_dolfinx.analysis.summary import shared_summary
from pfem_dolfinx.errors import RunFailed, StepFailed
from pfem_dolfinx.fe.parallel import (
    NodeMap,
    gather_cell_data,
    gather_nodal,
    gather_positions,
    scatter_nodal,
)
from pfem_dolfinx.fe.timing import Timers
from pfem_dolfinx.materials import MaterialState
from pfem_dolfinx.pfem.mesh_context import MeshContext, MeshFactory, MeshSettings
from pfem_dolfinx.pfem.rebuild import RebuildCriteria
from pfem_dolfinx.pfem.state import RunState
from pfem_dolfinx.pfem.workpiece import boundary_folds, remesh_workpiece
from pfem_dolfinx.physics.heat import HeatForms
from pfem_dolfinx.physics.mechanics import MechanicsForms
from pfem_dolfinx.units import ZERO_C_IN_K, kelvin

__all__ = [
    "DT_MIN_FRACTION",
    "EASY_ITERATIONS",
    "MIN_AREA_RATIO",
    "TEMPERATURE_CEILING",
    "Component",
    "PfemAnalysis",
    "PfemProblem",
    "RemeshPlan",
    "StepSolve",
    "check_temperature",
]

log = logging.getLogger("pfem_dolfinx")

#: A step with at most this many Newton iterations lets Δt grow back (after a cut-back).
EASY_ITERATIONS = 6
#: A PFEM step in which some cell keeps less than this fraction of its area is cut back: plastic
#: flow is isochoric and the elastic volume change is ~1e-3, so only a cell squeezed flat between
#: the tool and its neighbours loses half its area in a step; on test 2 one took a plastic strain
#: of 1.5e4 in that step and heated its node to 2075 °C (docs/model.md §5.7). A smaller step
#: always passes the check (the ratio tends to 1 with Δt), unlike a bound on the strain increment,
#: which a freshly transferred cell can exceed at any Δt.
MIN_AREA_RATIO = 0.5
#: The smallest Δt a cut-back may try, as a fraction of Δt_max: below the self-contact floor of
#: 1 % of Δt_max halved the default six times (1.6e-4), so that no converging run is stopped by
#: it; a run that needs less has lost a physical time scale and stops with its reason.
DT_MIN_FRACTION = 1e-5
#: With time.error_tolerance the first step is this fraction of the motion-limited Δt: the
#: error control has no history yet, and the start (first contact, first yield) is a knee.
ERROR_START = 0.1
#: A converged step whose temperature exceeds this multiple of the solidus (in K) is no solution
#: of the step: it is cut back like one that did not converge. 316L: 2 × 1648 K = 3023 °C, above
#: the boiling point of iron; the model has no melting and warns from the solidus on, so no state
#: it can represent comes near. Met after a rebuild on demand on test 2, where a Newton solve of
#: 23 iterations "converged" to a cell at 4.5e9 °C; the cut-backs and the rescue remesh then went
#: on through it (docs/pfem.md, "Rebuilding on demand").
TEMPERATURE_CEILING = 2.0


def check_temperature(max_temperature_K: float, solidus_C: float) -> None:
    """Raise :class:`~pfem_dolfinx.errors.StepFailed` when a step's largest temperature is
    beyond :data:`TEMPERATURE_CEILING` times the solidus (K), or not finite."""
    ceiling = TEMPERATURE_CEILING * kelvin(solidus_C)
    if not max_temperature_K <= ceiling:
        raise StepFailed(
            f"the temperature reached {max_temperature_K - ZERO_C_IN_K:.4g} °C, beyond "
            f"{ceiling - ZERO_C_IN_K:.0f} °C ({TEMPERATURE_CEILING:g} × the solidus in K): not a "
            f"solution of the step"
        )


class PfemAnalysis:
    """The time march of one PFEM problem into one output folder.

    Args:
        problem: The problem.
        output: Its output folder (``output.resume`` set: continue from its newest checkpoint).
    """

    def __init__(self, problem: PfemProblem, output: RunOutput) -> None:
        self.problem = problem
        self.output = output
        self.comm = output.comm
        self.scene = scene = problem.scene
        self.timers = Timers(self.comm)
        self.forms = MechanicsForms(self.comm, stabilization=scene.physics.stabilization)
        self.heat_forms = (
            HeatForms(self.comm, flux=False, **problem.heat_forms_options)
            if scene.physics.thermal
            else None
        )
        mat, solver = scene.material, scene.solver
        self.settings = MeshSettings(
            alpha_s=scene.physics.stabilization_alpha,
            max_iterations=solver.max_iterations,
            e_u=solver.e_u,
            e_p=solver.e_p,
            residual_guard=solver.residual_guard,
            contact_guard=problem.contact_guard,
            petsc_mechanics=dict(solver.petsc_mechanics),
            thermal=scene.physics.thermal,
            rho_c=mat.density_kg_per_m3 * mat.specific_heat_J_per_kgK,
            conductivity=mat.conductivity_W_per_mK,
            petsc_heat=dict(solver.petsc_heat),
            T0_K=kelvin(scene.initial.temperature_C),
            thermal_expansion_per_K=(
                mat.thermal_expansion_per_K if scene.physics.thermal_expansion else 0.0
            ),
        )
        #: Builds every mesh context of the run (first, remeshed, restarted).
        self.new_mesh = MeshFactory(problem.model, self.settings, self.forms, self.heat_forms,
                                    self.timers)  # fmt: skip
        self.solved: StepSolve | None = None
        self.run_state: RunState | None = None
        rm = scene.remesh
        self._checkpoint_due = False
        #: The on-demand rebuild test (None: every remesh.every_steps steps).
        self.rebuild = (
            RebuildCriteria(rm.keep_quality_ratio, rm.keep_max_stretch, rm.keep_max_steps,
                            self.comm)
            if rm.rebuild == "on-demand" and problem.remeshing else None
        )  # fmt: skip

    # --------------------------------------------------------------------------------------
    # initialize
    # --------------------------------------------------------------------------------------
    def _initial_state(self) -> RunState:
        problem, comm, T0 = self.problem, self.comm, self.settings.T0_K
        cloud, cells = problem.initial_particles()

        def initial(domain: Any) -> MaterialState:
            n_cells = domain.topology.index_map(domain.topology.dim).size_local
            return problem.model.initial_state((n_cells,), T0)

        mesh = self.new_mesh.from_cloud(comm, cloud, cells, initial, fields=False)
        run = RunState(mesh=mesh, cloud=cloud, cells=cells)
        if comm.rank != 0:
            run.cloud = run.cells = None
        run.counters.max_temperature_K = T0
        problem.on_new_mesh(run)
        return run

    def _restart_state(self, saved: checkpoints.Checkpoint) -> RunState:
        """The run state of a checkpoint: the mesh rebuilt from its cloud, the cell variables,
        the conducting bodies' temperatures and the problem's own state restored."""
        comm, root = self.comm, self.comm.rank == 0
        layout = self.new_mesh.layout

        def saved_cells(domain: Any) -> MaterialState:
            rows = comm.bcast(saved.cell_rows if root else None, root=0)
            n = domain.topology.index_map(domain.topology.dim).size_local
            idx = np.asarray(domain.topology.original_cell_index[:n], dtype=np.int64)
            return layout.unpack(np.asarray(rows).reshape(-1, layout.width)[idx])

        mesh = self.new_mesh.from_cloud(comm, saved.cloud, saved.cells, saved_cells, fields=True)
        for name, body in self.problem.bodies.items():
            nm = NodeMap.from_space(body.heat.space)
            scatter_nodal(saved.bodies_T[name] if root else None, body.heat.T_n, nm)
            body.heat.restore()
        run = RunState(mesh=mesh, cloud=saved.cloud, cells=saved.cells, history=saved.history)
        run.restore_scalars(saved.state)
        run.t = saved.t
        self.problem.restore_extras(saved.problem, saved.problem_arrays)
        return run

    # --------------------------------------------------------------------------------------
    # the march
    # --------------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """March to the end (or the problem's stop); returns the summary values.

        Raises:
            RunFailed: A step that does not converge after all cut-backs (the rows, fields,
                checkpoints and a partial summary written so far stay).
        """
        problem, output, scene = self.problem, self.output, self.scene
        end_time, dt0, dt_max = problem.time_span()
        if scene.time.error_tolerance > 0.0:
            dt0 *= ERROR_START  # the error control grows it from there
        self.end_time, self.dt_max = end_time, dt_max
        if output.resume is not None:
            saved = checkpoints.read(output.resume, self.comm, self.new_mesh.layout.fields)
            run = self._restart_state(saved)
            problem.on_new_mesh(run)
            for row in run.history:
                output.rows.append(row)
            output.summary["steps"] = len(run.history)
            t0, dt0, step0 = saved.t, saved.dt_next, saved.step
            log.info("restart from %s at t = %.6g s (step %d)", output.resume, t0, step0)
        else:
            if self.comm.rank == 0 and problem.checkpoints:
                checkpoints.remove_stale(output.directory)
            run = self._initial_state()
            t0, step0 = 0.0, 0
            n = self.comm.bcast(run.cloud.n if self.comm.rank == 0 else 0, root=0)
            log.info("%s", problem.describe(n))
        self.run_state = run
        name = "fields.pvd" if output.resume is None else f"fields_from_{step0:06d}.pvd"
        self.writer = (
            io.VTKFile(self.comm, output.fields_dir / name, "w") if scene.output.fields else None
        )
        if scene.output.fields:
            problem.open_series(output.fields_dir, name)
        bar = Progress(end_time)
        failure: RunFailed | None = None
        stats = None
        interrupt = Interrupt(self.comm)
        try:
            with interrupt.installed():
                stats = march(
                    end_time=end_time,
                    dt=dt0,
                    dt_max=dt_max,
                    attempt=self._attempt,
                    restore=self._restore,
                    accept=self._accept,
                    max_cutbacks=scene.time.max_cutbacks,
                    growth=scene.time.growth,
                    easy_iterations=EASY_ITERATIONS,
                    progress=bar.update,
                    start_time=t0,
                    start_step=step0,
                    dt_limit=lambda: min(
                        dt_max, run.dt_limit if problem.limit_motion else math.inf, run.dt_error
                    ),
                    after_step=self._after_step,
                    stop=lambda: run.stop or interrupt.stop(),
                    dt_min=DT_MIN_FRACTION * dt_max,
                )
        except RunFailed as err:
            failure = err
        finally:
            bar.close()
            if self.writer is not None:
                self.writer.close()
                problem.close_series()
        summary = self._finalize(run, stats, failure, completed=not interrupt.stopped)
        if interrupt.stopped:  # the partial summary stays; the runner reports "interrupted"
            self.output.update_summary(summary)
            raise KeyboardInterrupt
        return summary

    def _attempt(self, t: float, dt: float) -> StepResult:
        problem, run, timers = self.problem, self.run_state, self.timers
        mesh = run.mesh
        if self.rebuild is not None and not self.rebuild.bound(mesh):
            self.rebuild.bind(mesh, _cell_positions(mesh))  # a new mesh: the reference
        mesh.begin_attempt()
        if problem.predictor == "velocity":
            mesh.predict(dt)
        with timers("mechanics"):
            solved = problem.solve(mesh, t, dt)
        self.solved = solved
        with timers("fold_check"):
            folded = problem.remeshing and boundary_folds(mesh, run.cloud)
        if folded:
            raise StepFailed("the free boundary folds onto itself")
        if not mesh.stress_is_finite():
            raise StepFailed("non-finite stress")
        if problem.remeshing:
            ratio = mesh.smallest_area_ratio()
            if ratio < MIN_AREA_RATIO:
                raise StepFailed(
                    f"a cell shrank to {ratio:.3g} of its area in one step (a cell collapsing "
                    f"between the tool and its neighbours)"
                )
        if mesh.heat is not None:
            with timers("heat"):
                mesh.solve_heat_at_end(lambda: problem.solve_heat(mesh, solved, t, dt))
            check_temperature(mesh.heat.max_temperature(),
                              self.scene.material.solidus_temperature_C)  # fmt: skip
        return StepResult(iterations=solved.iterations)

    def _restore(self) -> None:
        problem, run = self.problem, self.run_state
        run.mesh.restore(problem.bodies.values())
        run.counters.failures_in_a_row += 1
        after = problem.rescue_after
        if after is not None and run.counters.failures_in_a_row % after == 0:
            # the same converged state on a mesh rebuilt with less protected and smoothed
            # harder: a cell squeezed against the tool, which no smaller step can get past, is
            # removed or reshaped (the transfer is the usual one)
            log.warning(
                "rescue remesh at t = %.6g s after %d failures",
                run.t, run.counters.failures_in_a_row,
            )  # fmt: skip
            with self.timers("remesh_and_transfer"):
                self._remesh(run.t, rescue=True)

    def _accept(self, t: float, dt: float, result: StepResult) -> None:
        problem, run, timers = self.problem, self.run_state, self.timers
        mesh, solved = run.mesh, self.solved
        Fc, Ff = problem.forces(mesh, solved)
        if problem.limit_motion:
            # the problem's limit (e.g. an approach) is floored at 1 % of Δt_max: a limit drawn
            # from Δu/Δt would otherwise feed back on itself where Δu does not shrink with Δt
            # (the elastic snap of a fresh mesh), and Δt would spiral to zero
            own = max(problem.step_limit(), 1e-2 * self.dt_max)
            run.dt_limit = min(self._motion_limit(mesh, dt), own)
        if problem.predictor == "velocity":
            mesh.keep_velocity(dt)
        tol = self.scene.time.error_tolerance
        if tol > 0.0:  # before the commit: the step's start and end states are both at hand
            run.dt_error = error_limited_step(dt, mesh.time_error(), tol)
        mesh.commit(problem.bodies.values())
        problem.after_commit(run, solved, t, dt)
        counters, ledger = run.counters, run.ledger
        if mesh.heat is not None:
            counters.max_temperature_K = max(
                counters.max_temperature_K, mesh.heat.max_temperature()
            )
            solidus = kelvin(self.scene.material.solidus_temperature_C)
            if counters.max_temperature_K > solidus and counters.solidus_travel_m is None:
                counters.solidus_travel_m = problem.tool_speed * t
                log.warning(
                    "the temperature exceeds the solidus (%.0f °C > %.0f °C) at %.3f mm of "
                    "travel: the model has no melting (docs/model.md §2)",
                    counters.max_temperature_K - ZERO_C_IN_K, solidus - ZERO_C_IN_K,
                    1e3 * problem.tool_speed * t,
                )  # fmt: skip
        ledger.plastic_work_J += problem.scale * dt * mesh.plastic_power()
        if solved.contact is not None:
            ledger.friction_work_J += problem.scale * dt * solved.contact.friction_power
            counters.max_penetration_m = max(counters.max_penetration_m, solved.contact.penetration)
        ledger.tool_work_J += Fc * problem.tool_speed * dt

        row = dict(
            time_s=t,
            tool_travel_m=problem.tool_speed * t,
            Fc_N=Fc,
            Ff_N=Ff,
            particles=mesh.domain.geometry.index_map().size_global,
            newton_iterations=result.iterations,
            dt_s=dt,
        )
        row.update(problem.measure(run, solved, t, row))
        counters.min_cell_area_m2 = min(counters.min_cell_area_m2, mesh.step.min_cell_area())
        run.history.append(row)  # the stopping rule sees this step
        run.stop = problem.stop(run, t, self.end_time)
        if run.stop:  # the reference of the speed figures: one LU factorization + solve
            with timers("lu_reference"):
                run.lu_time_s = mesh.step.time_linear_solve()
                run.lu_own_time_s = mesh.step.time_linear_solve(own_options=True)
        counters.failures_in_a_row = 0
        run.t = t
        # the last step always ends on a new mesh: its checkpoint, and the same final state as
        # a rebuild every step
        run.remeshed_last = problem.remeshing and (self._rebuild_due(t) or run.stop)
        if run.remeshed_last:
            with timers("remesh_and_transfer"):
                self._remesh(t, rescue=False)
        with timers("output"):
            self.output.add_row(**row)
            if self.writer is not None and len(run.history) % self.scene.output.fields_every == 0:
                self.writer.write_function(run.mesh.output_functions(), t)
                self.problem.write_series(t)

    def _remesh(self, t: float, *, rescue: bool) -> None:
        plan = self.problem.remesh_plan(t, rescue=rescue)
        remesh_workpiece(
            self.run_state,
            plan.params,
            self.new_mesh,
            timers=self.timers,
            protect=plan.protect,
            base_size=plan.base_size,
            project=plan.project,
            insert_ok=plan.insert_ok,
            split_at=plan.split_at,
        )
        self.problem.on_new_mesh(self.run_state)
        values = self.problem.after_remesh(self.run_state, t)
        if self.run_state.history:  # the row of the step that remeshed (the last converged)
            self.run_state.history[-1].update(values)

    def _rebuild_due(self, t: float) -> bool:
        """Whether the converged step ends with a new mesh: every ``remesh.every_steps`` steps,
        or on demand when a criterion of :class:`~pfem_dolfinx.pfem.rebuild.RebuildCriteria`
        holds for the moved mesh (the reasons counted in ``run.counters.rebuilds``)."""
        run = self.run_state
        if self.rebuild is None:
            return len(run.history) % self.scene.remesh.every_steps == 0
        split_at = self.problem.remesh_plan(t, rescue=False).split_at

        def chords_crossed() -> bool:
            x = gather_positions(run.mesh.domain)  # in the cloud's order (rank 0)
            crossed = False
            if self.comm.rank == 0:
                seg = run.cloud.boundary_index()
                points = split_at(x[seg[:, 0]], x[seg[:, 1]])
                crossed = bool(np.any(np.isfinite(points[:, 0])))
            return bool(self.comm.bcast(crossed, root=0))

        why = self.rebuild.reason(_cell_positions(run.mesh),
                                  chords_crossed if split_at is not None else None)  # fmt: skip
        if why is None:
            return False
        run.counters.rebuilds[why] = run.counters.rebuilds.get(why, 0) + 1
        return True

    def _motion_limit(self, mesh: MeshContext, dt: float) -> float:
        """Largest next Δt: each cell's nodes move at most ``time.motion_fraction`` of its mean
        edge (its local spacing) at this step's velocity — their whole displacement
        (``time.motion_limit = "absolute"``) or their displacement relative to its mean
        (``"relative"``)."""
        du = mesh.step.displacement_increment()[:, :2]
        nodes = _cell_nodes(mesh)
        X = _cell_positions(mesh, nodes)
        relative = self.scene.time.motion_limit == "relative"
        at_body = self._cells_at_a_body(mesh, nodes, X) if relative else None
        ratio = self.comm.allreduce(
            motion_ratio(du[nodes], X, dt, relative=relative, absolute_at=at_body), op=MPI.MAX
        )
        limit = self.scene.time.motion_fraction / ratio if ratio > 0 else math.inf
        return min(self.dt_max, limit)

    def _cells_at_a_body(self, mesh: MeshContext, nodes: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The cells with a node closer to a rigid body than the cell's mean edge at the end of
        the step (from the converged contact solve; none without one)."""
        contact = getattr(self.solved, "contact", None)
        at = np.zeros(len(nodes), dtype=bool)
        if contact is None or not contact.results:
            return at
        gap = np.full(mesh.step.V.dofmap.index_map.size_local
                      + mesh.step.V.dofmap.index_map.num_ghosts, np.inf)  # fmt: skip
        for r in contact.results.values():
            gap[contact.blocks] = np.minimum(gap[contact.blocks], r.gap)
        return gap[mesh.step.node_to_block(nodes)].min(axis=1) < mean_edge(X)

    def _after_step(self, step: int, t: float, dt_next: float) -> None:
        run = self.run_state
        if not self.problem.checkpoints:
            return
        if step % self.scene.output.checkpoint_every == 0:
            self._checkpoint_due = True
        # a checkpoint rebuilds the mesh from the cloud: right after a remesh only, the first
        # one at or after a due step (a mesh kept on demand, or remesh.every_steps > 1)
        if run.remeshed_last and (self._checkpoint_due or run.stop):
            self._checkpoint_due = False
            with self.timers("checkpoint"):
                checkpoints.write(
                    self.output.directory, self._checkpoint(t, dt_next, step), self.comm
                )

    def _checkpoint(self, t: float, dt_next: float, step: int) -> checkpoints.Checkpoint:
        """The checkpoint of the run right after a remesh (gathered on rank 0)."""
        run, problem = self.run_state, self.problem
        rows = gather_cell_data(run.mesh.fill_cell_data())
        bodies = {
            name: gather_nodal(body.heat.T_n, NodeMap.from_space(body.heat.space))
            for name, body in problem.bodies.items()
        }
        scalars, arrays = problem.checkpoint_extras()
        return checkpoints.Checkpoint(
            t=t, dt_next=dt_next, step=step, history=run.history, state=run.scalars(),
            problem=scalars, comm_size=self.comm.size, cloud=run.cloud, cells=run.cells,
            cell_rows=rows, cell_layout=run.mesh.layout.fields, bodies_T=bodies,
            problem_arrays=arrays,
        )  # fmt: skip

    # --------------------------------------------------------------------------------------
    # finalize
    # --------------------------------------------------------------------------------------
    def _finalize(
        self, run: RunState, stats: Any, failure: RunFailed | None, *, completed: bool = True
    ) -> dict[str, Any]:
        problem = self.problem
        summary: dict[str, Any] = {}
        try:
            if run.history:
                steady = self._steady(run)
                with self.timers("output"):
                    problem.write_files(run, self.output, steady, pictures=self.scene.output.png)
                summary = self.summary(run, steady, None if stats is None else stats.cutbacks)
                if failure is None and completed:
                    self.output.update_summary(summary)  # the march's summary, before the stage
                    with self.timers("after_march"):
                        summary.update(problem.after_march(run, self.output, steady))
                    summary["time_breakdown_s"] = self.timers.as_dict()
        except Exception as err:  # noqa: BLE001  (never mask the failure being reported)
            if failure is None:
                raise
            log.warning("no partial summary: %s", str(err))
        finally:
            run.mesh.destroy()  # every rank at the same point (see MeshContext.destroy)
            for body in problem.bodies.values():
                body.heat.destroy()
            problem.release()
        if failure is not None:
            self.output.update_summary(summary)
            raise failure
        return summary

    def _steady(self, run: RunState) -> measurements.SteadyStatistics:
        return self.problem.steady_statistics(run.history)

    def summary(
        self, run: RunState, steady: measurements.SteadyStatistics, cutbacks: int | None
    ) -> dict[str, Any]:
        """The summary values every PFEM problem reports (:func:`~pfem_dolfinx.analysis.summary.
        shared_summary`), then the problem's own, the timers and the LU yardsticks."""
        problem = self.problem
        out = shared_summary(run, steady, cutbacks, problem, self.comm)
        out.update(problem.summary(run, steady))
        out["time_breakdown_s"] = self.timers.as_dict()
        out["lu_factor_solve_s"] = run.lu_time_s
        out["lu_factor_solve_solver_options_s"] = run.lu_own_time_s
        return out


def _cell_nodes(mesh: MeshContext) -> np.ndarray:
    """The geometry nodes of the mesh's cells on this rank (cells, 3)."""
    return mesh.domain.geometry.dofmaps[0][: mesh.step.n_cells]


def _cell_positions(mesh: MeshContext, nodes: np.ndarray | None = None) -> np.ndarray:
    """The node positions of the mesh's cells on this rank (cells, 3, 2); ``nodes``: their
    :func:`_cell_nodes`, if at hand."""
    nodes = _cell_nodes(mesh) if nodes is None else nodes
    return mesh.domain.geometry.x[nodes][:, :, :2]
