"""The single-layer operator's one interface (bem/single_layer.py): the factory's choice and memory
check, and the dense and hierarchical operators against each other and against the dense solve
they wrap."""
from __future__ import annotations

import numpy as np
import pytest

import meshes
from bem import linalg, single_layer
from bem.failures import ProblemTooLarge
from bem.operator import assemble, discretise
from bem.single_layer import DenseOperator, HMatrixOperator, deflation, single_layer_operator


@pytest.fixture(scope="module")
def sphere():
    return meshes.sphere(1.0, 3)


def test_auto_is_dense_up_to_the_crossover_and_hierarchical_above(sphere, monkeypatch) -> None:
    dense = single_layer_operator(sphere)
    assert isinstance(dense, DenseOperator) and dense.method == "lu"
    assert dense.nbytes == 8 * (3 * sphere.n_elements) ** 2 and dense.assembly_seconds > 0
    monkeypatch.setattr("bem.hmatrix.CROSSOVER_ELEMENTS", sphere.n_elements - 1)
    fast = single_layer_operator(sphere)
    assert isinstance(fast, HMatrixOperator) and fast.method == "hmatrix"
    assert 0 < fast.nbytes < dense.nbytes and fast.assembly_seconds > 0
    x = np.random.default_rng(1).normal(size=(dense.discretisation.size, 2))
    # the far blocks' ACA tolerance 1e-7 bounds the product's relative error (measured 7.6e-9)
    assert np.linalg.norm(fast.apply(x) - dense.apply(x)) < 1e-7 * np.linalg.norm(dense.apply(x))
    assert isinstance(single_layer_operator(sphere, "dense"), DenseOperator)
    assert single_layer_operator(sphere, "gmres").method == "gmres"


def test_the_dense_operator_is_the_dense_solve_it_replaced(sphere) -> None:
    """Bit for bit: the deflated matrix assembled and solved by bem.linalg.solve, as the towed solve
    did before the interface."""
    disc = discretise(sphere)
    rhs = np.random.default_rng(2).normal(size=(disc.size, 3))
    x, info = DenseOperator(disc, deflation(disc)).solve(rhs)
    before, info_before = linalg.solve(assemble(disc, deflation=deflation(disc)), rhs)
    assert np.array_equal(x, before) and info == info_before


def test_the_memory_of_the_chosen_method_is_checked_before_the_surface_is_discretised(sphere, monkeypatch) -> None:
    monkeypatch.setattr(single_layer, "discretise", lambda *a, **k: pytest.fail("discretised despite the refusal"))
    monkeypatch.setattr(linalg, "available_memory", lambda: 2 ** 20)
    with pytest.raises(ProblemTooLarge, match="1280 elements for the dense lu solve need about"):
        single_layer_operator(sphere)
    with pytest.raises(ProblemTooLarge, match="1280 elements for the hierarchical-matrix solve need about"):
        single_layer_operator(sphere, "hmatrix", n_rhs=1)
    with pytest.raises(ValueError, match="method must be one of auto, dense, lu, gmres, hmatrix"):
        single_layer_operator(sphere, "fast")
