"""Nonlinear solves with PETSc SNES through :class:`dolfinx.fem.petsc.NonlinearProblem`.

:class:`SnesSolver` wraps one residual ``F(u; v) = 0`` with

- defaults: Newton with line search off (``newtonls`` + ``basic``), direct solve by MUMPS LU;
- a documented options prefix per field: :data:`MECHANICS_PREFIX` (``pfem_mech_``) and
  :data:`HEAT_PREFIX` (``pfem_heat_``);
- a dict of PETSc options coming from the scene, applied on top of the defaults;
- global PETSc options with the same prefix (command line, ``PETSC_OPTIONS``), which take
  precedence over both: e.g. ``-pfem_mech_snes_monitor`` or ``-pfem_mech_snes_rtol 1e-12``.

Precedence, lowest first: :data:`DEFAULT_OPTIONS` < scene dict < global options database.
Every solve returns a :class:`SolveInfo`; a solve that does not converge raises
:class:`ConvergenceError` carrying it (the time-step cut-back catches it, nothing hides it).

Note that petsc4py does not read ``sys.argv`` unless initialised with it
(``petsc4py.init(sys.argv)`` before the first ``from petsc4py import PETSc``); the
``PETSC_OPTIONS`` environment variable always works.
"""

import contextlib
import logging
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import dolfinx.fem
import dolfinx.fem.petsc
import ufl
from mpi4py import MPI
from petsc4py import PETSc

__all__ = [
    "DEFAULT_OPTIONS",
    "HEAT_PREFIX",
    "MECHANICS_PREFIX",
    "ConvergenceError",
    "SnesSolver",
    "SolveInfo",
]

logger = logging.getLogger(__name__)

MECHANICS_PREFIX = "pfem_mech_"
"""Options prefix of the mechanical (u, p) solve."""

HEAT_PREFIX = "pfem_heat_"
"""Options prefix of the thermal solve."""

DEFAULT_OPTIONS: Mapping[str, Any] = {
    "snes_type": "newtonls",
    "snes_linesearch_type": "basic",
    "snes_rtol": 1e-10,
    "snes_atol": 1e-12,
    "snes_max_it": 25,
    "ksp_type": "preonly",
    "pc_type": "lu",
    "pc_factor_mat_solver_type": "mumps",
}
"""Options applied before the scene's (keys without prefix): Newton with full steps, MUMPS LU.

PETSc's default step tolerance (``snes_stol`` 1e-8) is kept, so that a step whose residual is at
roundoff level from the start still converges (by ``CONVERGED_SNORM_RELATIVE``). The docs/model.md
§5
increment criteria (e_u = e_p = 1e-3) belong to the time step: install them with
``SnesSolver.snes.setConvergenceTest``.
"""

_SNES_REASONS = {
    int(v): k for k, v in vars(PETSc.SNES.ConvergedReason).items() if not k.startswith("_")
}


@dataclass(frozen=True)
class SolveInfo:
    """Outcome of one nonlinear solve.

    Attributes:
        converged: True when SNES reports a positive converged reason.
        reason: PETSc ``SNESConvergedReason`` code.
        reason_name: Name of ``reason`` (e.g. ``"CONVERGED_FNORM_RELATIVE"``).
        iterations: Newton iterations taken.
        linear_iterations: Total linear (KSP) iterations.
        residual_norm: Final residual 2-norm.
    """

    converged: bool
    reason: int
    reason_name: str
    iterations: int
    linear_iterations: int
    residual_norm: float


class ConvergenceError(RuntimeError):
    """A nonlinear solve that did not converge.

    Attributes:
        info: The :class:`SolveInfo` of the failed solve.
        prefix: Options prefix of the solver that failed.
    """

    def __init__(self, prefix: str, info: SolveInfo):
        """Build the message from the prefix and the solve outcome."""
        super().__init__(
            f"SNES '{prefix}' did not converge: {info.reason_name} (reason {info.reason}) "
            f"after {info.iterations} iterations, residual norm {info.residual_norm:.3e}"
        )
        self.prefix = prefix
        self.info = info


class SnesSolver:
    """A dolfinx :class:`NonlinearProblem` with pfem defaults, prefixes and error reporting.

    Example::

        solver = SnesSolver(F, w, bcs=bcs, prefix=MECHANICS_PREFIX,
                            options={"snes_rtol": 1e-9})
        info = solver.solve()   # raises ConvergenceError on divergence
    """

    def __init__(
        self,
        F: ufl.Form,
        u: dolfinx.fem.Function,
        *,
        prefix: str,
        bcs: Sequence[dolfinx.fem.DirichletBC] = (),
        options: Mapping[str, Any] | None = None,
        J: ufl.Form | None = None,
        form_compiler_options: dict | None = None,
        jit_options: dict | None = None,
    ):
        """Compile the forms, create the SNES and apply the options.

        Args:
            F: Residual form, linear in the test function.
            u: Unknown Function; its values are the initial guess, overwritten by the solution.
            prefix: PETSc options prefix, ending with ``_`` (:data:`MECHANICS_PREFIX`,
                :data:`HEAT_PREFIX`, ...).
            bcs: Dirichlet conditions on ``u``'s space.
            options: PETSc options from the scene, keys without prefix (``"snes_rtol"``, ...);
                they override :data:`DEFAULT_OPTIONS` and are overridden by global options
                carrying ``prefix``.
            J: Jacobian form; by default the Gateaux derivative of ``F``.
            form_compiler_options: FFCx options.
            jit_options: CFFI JIT options.

        Raises:
            ValueError: If ``prefix`` is empty or does not end with ``_``.
        """
        if not prefix or not prefix.endswith("_"):
            raise ValueError(f"PETSc options prefix must be non-empty and end with '_': {prefix!r}")
        self._prefix = prefix
        self._problem = dolfinx.fem.petsc.NonlinearProblem(
            F,
            u,
            petsc_options_prefix=prefix,
            bcs=list(bcs),
            J=J,
            form_compiler_options=form_compiler_options,
            jit_options=jit_options,
        )
        self.options = {**DEFAULT_OPTIONS, **(options or {})}
        self._set_from_options()

    @contextlib.contextmanager
    def _options_inserted(self, *, report: bool = False) -> Iterator[None]:
        """The options not already set globally, in PETSc's database for the duration
        (``report``: log each one a global option overrides).

        Some options are read only when the solver first works: MUMPS reads its
        ``mat_mumps_*`` controls when it factorizes (its analysis at the first solve), not at
        ``setFromOptions``; so they are inserted around every solve as well, and removed after,
        so that nothing of one solver's options is left for the next with the same prefix.
        """
        db = PETSc.Options()
        inserted = []
        for key, value in self.options.items():
            name = f"{self._prefix}{key}"
            if db.hasName(name):
                if report:
                    logger.debug("global option -%s overrides scene/default value %r", name, value)
                continue
            db.setValue(name, _option_string(value))
            inserted.append(name)
        try:
            yield
        finally:
            for name in inserted:
                db.delValue(name)

    def _set_from_options(self) -> None:
        """Insert options not already set globally, call setFromOptions, remove the insertions."""
        with self._options_inserted(report=True):
            self.snes.setFromOptions()

    @property
    def prefix(self) -> str:
        """The options prefix of this solver."""
        return self._prefix

    @property
    def problem(self) -> dolfinx.fem.petsc.NonlinearProblem:
        """The underlying dolfinx problem."""
        return self._problem

    @property
    def snes(self) -> PETSc.SNES:
        """The PETSc SNES (e.g. to install a custom convergence test)."""
        return self._problem.solver

    def destroy(self) -> None:
        """Destroy the PETSc objects (SNES, matrices, vectors) now, on every rank at once.

        Call it on all ranks at the same point of the program. Destroying a direct solver is
        collective (MUMPS frees its instance with MPI calls), so leaving it to the garbage
        collector, whose timing differs between ranks, can deadlock a parallel run: one rank
        in the destructor, the other already in PETSc's finalization (observed at the end of a
        2-rank cut). A destroyed object's later ``destroy()`` (the problem's ``__del__``) is a
        no-op.
        """
        problem = self._problem
        for obj in (problem.solver, problem.A, problem.P_mat, problem.b, problem.x):
            if obj is not None:
                obj.destroy()

    def solve(self) -> SolveInfo:
        """Solve ``F(u) = 0`` starting from the current values of ``u``.

        Returns:
            The :class:`SolveInfo` of the converged solve.

        Raises:
            ConvergenceError: If SNES does not report convergence.
        """
        with self._options_inserted():
            self._problem.solve()
        snes = self.snes
        reason = int(snes.getConvergedReason())
        info = SolveInfo(
            converged=reason > 0,
            reason=reason,
            reason_name=_SNES_REASONS.get(reason, "UNKNOWN"),
            iterations=int(snes.getIterationNumber()),
            linear_iterations=int(snes.getLinearSolveIterations()),
            residual_norm=float(snes.getFunctionNorm()),
        )
        if not info.converged:
            raise ConvergenceError(self._prefix, info)
        logger.info(
            "SNES %s converged: %s in %d iterations, |F| = %.3e",
            self._prefix,
            info.reason_name,
            info.iterations,
            info.residual_norm,
        )
        return info

    def factor_solve_time(self, *, repeats: int = 3, own_options: bool = False) -> float:
        """Wall time (s, best of ``repeats``, the maximum over the ranks) of one factorization
        plus solve of the last assembled Jacobian with a fresh KSP: the symbolic analysis, the
        numeric factorization and one solve, as after a remesh.

        By default the KSP has this solver's KSP and PC types and factor package with their own
        defaults (MUMPS as it comes: the yardstick of the speed figures, which does not move when
        the solver's controls are tuned); ``own_options``: it reads this solver's options as
        well (e.g. the ``mat_mumps_*`` controls of the mechanical solve).
        """
        import math
        import time

        A = self.snes.getJacobian()[0]
        inner = self.snes.getKSP()
        comm = A.getComm().tompi4py()
        best = math.inf
        for _ in range(repeats):
            ksp = PETSc.KSP().create(comm)
            if own_options:
                ksp.setOptionsPrefix(self._prefix)
            else:
                ksp.setType(inner.getType())
                ksp.getPC().setType(inner.getPC().getType())
                solver_type = inner.getPC().getFactorSolverType()
                if solver_type:
                    ksp.getPC().setFactorSolverType(solver_type)
            b, x = A.createVecs()
            b.set(1.0)
            with self._options_inserted() if own_options else contextlib.nullcontext():
                t0 = time.perf_counter()
                ksp.setOperators(A)
                if own_options:
                    ksp.setFromOptions()
                ksp.setUp()
                ksp.solve(b, x)
                best = min(best, time.perf_counter() - t0)
            ksp.destroy()
            b.destroy()
            x.destroy()
        return comm.allreduce(best, op=MPI.MAX)


def _option_string(value: Any) -> str:
    """PETSc option string of a Python value (booleans as ``true``/``false``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return ""
    return str(value)
