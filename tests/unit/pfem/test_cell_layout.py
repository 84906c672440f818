"""The cell layout is the material model's: the internal variables it declares, nothing wired in.

What a model declares (``internal_variables``) decides the columns of the DG0 block that carries
the cell variables between meshes and into checkpoints; packing and unpacking a state is exact,
and a checkpoint of another layout is refused in one line.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from mpi4py import MPI

from pfem_dolfinx import materials
from pfem_dolfinx.analysis import checkpoints
from pfem_dolfinx.errors import InputError
from pfem_dolfinx.materials.base import InternalVariable
from pfem_dolfinx.pfem.cell_layout import CellLayout
from pfem_dolfinx.pfem.particles import ParticleCloud

# The block of the 316L model as every earlier version wrote it into its checkpoints: a
# checkpoint of those versions restarts only if the declared variables land in these columns.
WRITTEN_BEFORE = (("tau_dev", 4), ("eps_p", 1), ("rho_i", 1), ("c_v", 1), ("eps_p_rate", 1),
                  ("plastic_power", 1), ("sigma_y", 1))  # fmt: skip


def _random_state(model, n: int, seed: int = 0) -> materials.MaterialState:
    """A state with every field and internal variable random (nothing left at its initial
    value, so a column that went astray shows)."""
    rng = np.random.default_rng(seed)
    st = model.initial_state((n,), 293.15)
    return st.replace(
        tau_dev=rng.normal(size=(n, 4)),
        **{f: rng.random(n) for f in ("eps_p", "eps_p_rate", "plastic_power", "sigma_y")},
        **{k: rng.random(n) for k in st.internal},
    )


def test_the_316l_model_declares_rho_i_and_c_v_in_the_columns_of_older_checkpoints():
    model = materials.create("dislocation-density")
    assert [v.name for v in model.internal_variables] == ["rho_i", "c_v"]
    layout = CellLayout.of(model)
    assert layout.fields == WRITTEN_BEFORE
    assert layout.width == 10  # the ten cell variables of docs/model.md §4.5
    assert layout.output == ("eps_p", "eps_p_rate", "rho_i", "c_v", "plastic_power")


@pytest.mark.parametrize("name", ["johnson-cook", "linear-hardening"])
def test_a_model_without_structure_carries_no_structure_columns(name):
    model = materials.create(name)
    assert model.internal_variables == ()
    state = model.initial_state((3,), 293.15)
    assert state.internal == {}
    with pytest.raises(AttributeError, match="rho_i"):
        _ = state.rho_i
    layout = CellLayout.of(model)
    assert "rho_i" not in layout.column and "c_v" not in layout.column
    assert layout.width == 8


@pytest.mark.parametrize("name", ["dislocation-density", "johnson-cook"])
def test_pack_then_unpack_gives_the_state_back_bit_for_bit(name):
    model = materials.create(name)
    layout = CellLayout.of(model)
    state = _random_state(model, 17)
    rows = layout.pack(state)
    assert rows.shape == (17, layout.width)
    back = layout.unpack(rows)
    assert back.internal.keys() == state.internal.keys()
    for f in ("tau_dev", "eps_p", "eps_p_rate", "plastic_power", "sigma_y", *state.internal):
        np.testing.assert_array_equal(getattr(back, f), getattr(state, f), err_msg=f)
    # each column is where the layout says: the plastic power (the remesh's indicator) too
    np.testing.assert_array_equal(rows[:, layout.column["plastic_power"]], state.plastic_power)


def test_a_variable_a_model_declares_gets_its_own_column():
    """A model that declares one more variable (a grain size, say) has it carried: the layout
    follows the declaration, not a list of names in the code around the model."""
    base = materials.create("dislocation-density")
    extra = InternalVariable("d_g", "m", "grain size (m)", "grain_size_m", "mean grain size")

    @dataclasses.dataclass
    class WithGrain:
        internal_variables: tuple = (*base.internal_variables, extra)

    layout = CellLayout.of(WithGrain())
    assert [n for n, _ in layout.fields][2:5] == ["rho_i", "c_v", "d_g"]
    state = _random_state(base, 5)
    state = dataclasses.replace(state, internal={**state.internal, "d_g": np.arange(5.0)})
    back = layout.unpack(layout.pack(state))
    np.testing.assert_array_equal(back.d_g, np.arange(5.0))
    np.testing.assert_array_equal(back.rho_i, state.rho_i)


def test_a_checkpoint_of_another_layout_is_refused_in_one_line(tmp_path):
    dd = CellLayout.of(materials.create("dislocation-density"))
    jc = CellLayout.of(materials.create("johnson-cook"))
    cloud = ParticleCloud.from_arrays(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    rows = dd.pack(_random_state(materials.create("dislocation-density"), 1))
    saved = checkpoints.Checkpoint(
        t=1e-6, dt_next=1e-7, step=3, history=[], state={}, problem={}, comm_size=1,
        cloud=cloud, cells=np.array([[0, 1, 2]]), cell_rows=rows, cell_layout=dd.fields,
        bodies_T={}, problem_arrays={},
    )  # fmt: skip
    checkpoints.write(tmp_path, saved, MPI.COMM_SELF)
    back = checkpoints.read(tmp_path, MPI.COMM_SELF, dd.fields)
    assert back.cell_layout == dd.fields
    np.testing.assert_array_equal(back.cell_rows, rows)
    with pytest.raises(InputError) as info:
        checkpoints.read(tmp_path, MPI.COMM_SELF, jc.fields)
    message = str(info.value)
    assert "\n" not in message and "another cell layout" in message
    assert "rho_i" in message  # it names what the checkpoint holds
