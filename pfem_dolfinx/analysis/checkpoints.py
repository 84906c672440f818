"""Checkpoints of a PFEM run and the restart from them (``pfem run SCENE --out DIR --restart``).

A :class:`Checkpoint` is plain data: everything a restart needs, taken right after a remesh so
that the restart rebuilds the very same mesh from the particle cloud. :func:`write` stores it as
``checkpoint_<step>.npz`` (rank 0: the cloud, its triangles, the cell rows in the named layout
of :mod:`pfem_dolfinx.pfem.cell_layout`, the conducting bodies' temperatures, the problem's own
arrays) and ``checkpoint_<step>.json`` (time, next Δt, step, the ledger and counters, the history
of rows, the problem's scalars, the cell layout); the JSON is written last and marks a complete
checkpoint. :func:`read` gives the newest one back; the lifecycle builds the run from it
(:meth:`~pfem_dolfinx.analysis.lifecycle.PfemAnalysis.run`), and a restart continues the same
history to roundoff. This module knows nothing of the lifecycle or of problems.

Importing this module is light (the CLI finds a checkpoint before the numerical modules load).
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pfem_dolfinx.errors import InputError

if TYPE_CHECKING:
    from mpi4py import MPI

    from pfem_dolfinx.pfem.particles import ParticleCloud

__all__ = ["PREFIX", "Checkpoint", "latest", "read", "remove_stale", "write"]

log = logging.getLogger("pfem_dolfinx")

PREFIX = "checkpoint"


@dataclasses.dataclass
class Checkpoint:
    """What a restart needs, taken right after a remesh (the mesh is the cloud's).

    The arrays are rank 0's (None elsewhere); the scalars are the same on every rank.

    Attributes:
        t: Time of the last converged step (s).
        dt_next: The Δt the march tries next (s).
        step: Steps done.
        history: Every row of the run so far.
        state: The ledger and the counters as plain values (:meth:`RunState.scalars
            <pfem_dolfinx.pfem.state.RunState.scalars>`).
        problem: The problem's own JSON scalars.
        comm_size: Ranks of the run that wrote it.
        cloud: The particle cloud (with its nodal fields) the mesh is built from.
        cells: Its triangles.
        cell_rows: The cell variables in the cells' order, in the columns of ``cell_layout``.
        cell_layout: Those columns, (name, width) in order (:attr:`~pfem_dolfinx.pfem.
            cell_layout.CellLayout.fields` of the model's layout).
        bodies_T: The nodal temperature of each conducting body, by name.
        problem_arrays: The problem's own arrays.
    """

    t: float
    dt_next: float
    step: int
    history: list[dict[str, Any]]
    state: dict[str, Any]
    problem: dict[str, Any]
    comm_size: int
    cloud: ParticleCloud | None = None
    cells: np.ndarray | None = None
    cell_rows: np.ndarray | None = None
    cell_layout: tuple[tuple[str, int], ...] = ()
    bodies_T: dict[str, np.ndarray] | None = None
    problem_arrays: dict[str, np.ndarray] | None = None


def latest(directory: Path) -> Path | None:
    """The newest complete checkpoint of an output folder (path without suffix), or None."""
    done = sorted(Path(directory).glob(f"{PREFIX}_[0-9]*.json"))
    return done[-1].with_suffix("") if done else None


def remove_stale(directory: Path) -> None:
    """A fresh run: the checkpoints of an earlier run in this folder are not its own."""
    for old in Path(directory).glob(f"{PREFIX}_[0-9]*.*"):
        old.unlink()


def write(directory: Path, checkpoint: Checkpoint, comm: MPI.Comm) -> None:
    """Store a checkpoint in ``directory`` (rank 0 writes; every rank returns together)."""
    if comm.rank != 0:
        comm.Barrier()
        return
    c, cloud = checkpoint, checkpoint.cloud
    data = {
        "ids": cloud.ids, "x": cloud.x, "boundary": cloud.boundary, "protected": cloud.protected,
        "cells": c.cells, "cell_rows": c.cell_rows,
    }  # fmt: skip
    data.update({f"field_{k}": v for k, v in cloud.fields.items()})
    data.update({f"body_T_{k}": v for k, v in c.bodies_T.items()})
    data.update({f"problem_{k}": v for k, v in c.problem_arrays.items()})
    stem = directory / f"{PREFIX}_{c.step:06d}"
    tmp = directory / f"{PREFIX}.tmp.npz"
    np.savez(tmp, **data)
    meta = {
        "t": c.t, "dt_next": c.dt_next, "step": c.step, "next_id": int(cloud.next_id),
        "state": c.state, "problem": c.problem, "history": c.history,
        "comm_size": c.comm_size, "cell_layout": [list(f) for f in c.cell_layout],
    }  # fmt: skip
    (directory / f"{PREFIX}.tmp.json").write_text(json.dumps(meta), encoding="utf-8")
    tmp.replace(stem.with_suffix(".npz"))  # the json last: it marks a complete checkpoint
    (directory / f"{PREFIX}.tmp.json").replace(stem.with_suffix(".json"))
    log.info("checkpoint at t = %.6g s (step %d)", c.t, c.step)
    comm.Barrier()


def read(
    directory: Path, comm: MPI.Comm, layout: tuple[tuple[str, int], ...] | None = None
) -> Checkpoint:
    """The newest checkpoint of ``directory`` (the arrays on rank 0).

    Raises:
        InputError: If ``layout`` is given and the checkpoint's cell layout is another (a
            checkpoint of another material model, or of a version that stored other columns).
    """
    from pfem_dolfinx.pfem.particles import ParticleCloud

    stem = latest(Path(directory))
    meta = json.loads(stem.with_suffix(".json").read_text(encoding="utf-8"))
    saved = tuple((str(n), int(w)) for n, w in meta.get("cell_layout", []))
    if layout is not None and saved != tuple(layout):
        raise InputError(
            f"--restart: {stem}.json was written with another cell layout "
            f"({', '.join(n for n, _ in saved)}; this model's: {', '.join(n for n, _ in layout)})"
        )
    out = Checkpoint(
        t=meta["t"], dt_next=meta["dt_next"], step=meta["step"], history=meta["history"],
        state=meta["state"], problem=meta["problem"], comm_size=meta["comm_size"],
        cell_layout=saved,
    )  # fmt: skip
    if comm.rank == 0:
        data = np.load(stem.with_suffix(".npz"))
        fields = {k[6:]: data[k] for k in data.files if k.startswith("field_")}
        out.cloud = ParticleCloud(
            ids=data["ids"], x=data["x"], fields=fields, boundary=data["boundary"],
            protected=data["protected"], next_id=meta["next_id"],
        )  # fmt: skip
        out.cells = data["cells"]
        out.cell_rows = data["cell_rows"]
        out.bodies_T = {k[7:]: data[k] for k in data.files if k.startswith("body_T_")}
        out.problem_arrays = {k[8:]: data[k] for k in data.files if k.startswith("problem_")}
    return out
