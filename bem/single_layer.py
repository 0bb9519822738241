"""The single-layer operator the solves use: the dense or the hierarchical matrix behind one interface.

The operator is the deflated single-layer matrix of a discretisation (bem/DESIGN.md section 2),

    (A q)_i + n_i (sum_j N_j . q_j) / l_k,      A[3i:3i+3, 3j:3j+3] = int_Ej G(x_i - y) dS_y,

the rank-one term (:func:`deflation`) within each body k fixing the null space of the single
layer on a closed surface.  Two representations satisfy :class:`SingleLayerOperator`:

* :class:`DenseOperator`: the whole 3N x 3N matrix (:func:`bem.operator.assemble`), solved by
  LU or GMRES as :mod:`bem.linalg` picks;
* :class:`HMatrixOperator`: the hierarchical matrix (:func:`bem.hmatrix.assemble`), solved by
  GMRES with its block-Jacobi preconditioner (:func:`bem.hmatrix.solve`).

:func:`single_layer_operator` is the one place that picks between them: it checks the memory of
the chosen method before any work (:func:`check_memory`), discretises the surface and assembles.
The towed solve (:func:`bem.towed.solve_towed`) and the flow of a given surface velocity
(:func:`bem.flow.single_layer_density`, behind :func:`bem.flow.swimmer_flow`) solve through it.
"""
from __future__ import annotations

import time
from typing import Protocol

import numpy as np

from bem import hmatrix, linalg
from bem.geometry import Surface
from bem.operator import Discretisation, QuadratureOptions, assemble, discretise

METHODS = ("auto", "dense", "lu", "gmres", "hmatrix")
"""Solve methods of the single-layer equation: the hierarchical matrix, the dense matrix
(``"dense"``: LU or GMRES as :func:`bem.linalg.choose_method` picks; ``"lu"``, ``"gmres"``
forced), or ``"auto"``: dense up to :data:`bem.hmatrix.CROSSOVER_ELEMENTS` elements, hierarchical
above."""


class SingleLayerOperator(Protocol):
    """The deflated single-layer matrix of a discretisation, assembled, and its solve.

    discretisation : the :class:`bem.operator.Discretisation` it is the matrix of; unknowns
        ``x`` (3N, C) are its elements' force densities over ``8 pi mu`` (``u = A x``), in its
        element order.
    method : the solve it makes: "lu" or "gmres" (dense), or "hmatrix".
    nbytes : bytes of the stored operator (the dense matrix, or the hierarchical matrix's blocks).
    assembly_seconds : wall time of its assembly.
    """

    discretisation: Discretisation
    method: str
    assembly_seconds: float

    @property
    def nbytes(self) -> int:
        """Bytes of the stored operator."""
        ...

    def apply(self, x: np.ndarray) -> np.ndarray:
        """``A x`` (deflation included) for x (3N,) or (3N, C)."""
        ...

    def solve(self, rhs: np.ndarray) -> tuple[np.ndarray, linalg.SolveInfo]:
        """``x`` (3N, C) with ``A x = rhs`` for every column of rhs (3N, C), and what the solve did; a
        solve that ends above its tolerance warns with :class:`bem.failures.NotConvergedWarning` and
        says so in the :class:`bem.linalg.SolveInfo`."""
        ...


def deflation(disc: Discretisation) -> tuple[np.ndarray, np.ndarray]:
    """Rank-one deflation ``n_i (N_j . q_j) / l_k`` within each body k (module doc; bem/DESIGN.md
    section 2), ``l_k`` the body's equal-area radius.

    Returns the row vectors ``n_i / l_k`` and the column vectors ``N_j = int_{E_j} n dS``, each
    (N, 3), for :func:`bem.operator.assemble` and :func:`bem.hmatrix.assemble`.
    """
    area = np.bincount(disc.surface.body, disc.moments.area)
    radius = np.sqrt(area / (4.0 * np.pi))
    return disc.normals / radius[disc.surface.body, None], disc.moments.normal


class DenseOperator:
    """:class:`SingleLayerOperator` as the whole matrix (:func:`bem.operator.assemble`, float64,
    Fortran order), assembled on construction.

    terms : the deflation ``(row, col)`` (:func:`deflation`), or None for the bare single layer.
    method : "lu", "gmres" or "auto" (:func:`bem.linalg.choose_method` by the number of unknowns).
    """

    def __init__(self, disc: Discretisation, terms: tuple[np.ndarray, np.ndarray] | None, method: str = "auto"):
        begin = time.perf_counter()
        self.discretisation = disc
        self.method = linalg.choose_method(disc.size, method)
        self.matrix = assemble(disc, deflation=terms)
        self.assembly_seconds = time.perf_counter() - begin

    @property
    def nbytes(self) -> int:
        """Bytes of the dense matrix."""
        return int(self.matrix.nbytes)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """``A x`` (:func:`bem.linalg.product`)."""
        return linalg.product(self.matrix, x)

    def solve(self, rhs: np.ndarray) -> tuple[np.ndarray, linalg.SolveInfo]:
        """:func:`bem.linalg.solve` with ``method``."""
        return linalg.solve(self.matrix, rhs, method=self.method)


class HMatrixOperator:
    """:class:`SingleLayerOperator` as the hierarchical matrix (:func:`bem.hmatrix.assemble`),
    assembled on construction and solved by :func:`bem.hmatrix.solve`.

    terms : the deflation ``(row, col)`` (:func:`deflation`), added in the product, or None.
    options : :class:`bem.hmatrix.HMatrixOptions` (default tolerance 1e-7: R agrees with the dense
        solve to 1e-7 of its norm, bem/DESIGN.md section 5).
    """

    method = "hmatrix"

    def __init__(self, disc: Discretisation, terms: tuple[np.ndarray, np.ndarray] | None,
                 options: hmatrix.HMatrixOptions | None = None):
        self.discretisation = disc
        self.options = options or hmatrix.HMatrixOptions()
        self.matrix = hmatrix.assemble(disc, self.options, terms)
        self.assembly_seconds = self.matrix.assembly_seconds

    @property
    def nbytes(self) -> int:
        """Bytes of the stored blocks (:attr:`bem.hmatrix.HMatrix.nbytes`)."""
        return self.matrix.nbytes

    def apply(self, x: np.ndarray) -> np.ndarray:
        """``A x`` by the hierarchical matrix's product."""
        return self.matrix @ x

    def solve(self, rhs: np.ndarray) -> tuple[np.ndarray, linalg.SolveInfo]:
        """:func:`bem.hmatrix.solve` (GMRES, block Jacobi) with ``options``."""
        return hmatrix.solve(self.matrix, rhs, self.options)


def check_memory(n_elements: int, method: str = "auto", options: hmatrix.HMatrixOptions | None = None,
                 n_rhs: int = 6) -> str:
    """Pick the method for ``n_elements`` (:data:`METHODS`) and refuse a problem that cannot fit.

    n_rhs : right-hand sides solved at once (6 per body for the towed solve), for GMRES's Krylov
        basis in the hierarchical solve.

    Returns "hmatrix" or the dense :mod:`bem.linalg` method ("lu" or "gmres"); raises
    :class:`bem.failures.ProblemTooLarge` with the estimate and the fix
    (:func:`bem.linalg.check_fits`: the dense matrices, :func:`bem.hmatrix.required_memory`), before
    any work; ValueError for a method not in :data:`METHODS`."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    if method == "auto":
        method = "hmatrix" if n_elements > hmatrix.CROSSOVER_ELEMENTS else "dense"
    if method != "hmatrix":
        return linalg.check_memory(n_elements, "auto" if method == "dense" else method)
    # the model is the measured peak (bem/DESIGN.md): 90 % of the available memory, as the dense solve
    linalg.check_fits(f"{n_elements} elements for the hierarchical-matrix solve",
                      hmatrix.required_memory(n_elements, options, n_rhs),
                      lambda fraction: f"use a coarser mesh (at most about {int(n_elements * fraction)} elements)",
                      memory_share=0.9)
    return "hmatrix"


def single_layer_operator(surface: Surface, method: str = "auto", quadrature: QuadratureOptions | None = None,
                          options: hmatrix.HMatrixOptions | None = None, n_rhs: int = 6) -> SingleLayerOperator:
    """The single-layer operator of ``surface`` by ``method`` (:data:`METHODS`), assembled.

    The memory of the chosen method is checked first (:func:`check_memory`, for ``n_rhs``
    right-hand sides solved at once), then ``surface`` is discretised with ``quadrature`` and the
    matrix assembled with the deflation of each body (:func:`deflation`).  ``options`` are the
    hierarchical matrix's.  Raises
    :class:`bem.failures.ProblemTooLarge` or ValueError as :func:`check_memory` does, before any work.
    """
    method = check_memory(surface.n_elements, method, options, n_rhs)
    disc = discretise(surface, quadrature)
    if method == "hmatrix":
        return HMatrixOperator(disc, deflation(disc), options)
    return DenseOperator(disc, deflation(disc), method)
