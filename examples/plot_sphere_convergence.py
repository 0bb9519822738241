"""
The resistance of a sphere converges with the mesh
==================================================

The curved unit sphere at three resolutions against Stokes' law: the
translational resistance is :math:`6 \\pi \\mu a` and the rotational one
:math:`8 \\pi \\mu a^3`.  The error falls as :math:`h^4` and :math:`h^3`
(``tests/test_towed.py::test_sphere_convergence_order`` asserts the orders).
"""
import matplotlib.pyplot as plt
import numpy as np

import bem
import meshes

elements, translation, rotation = [], [], []
for subdivisions in (1, 2, 3):
    surface = meshes.sphere(1.0, subdivisions)
    diagonal = np.diag(bem.resistance(surface).resistance)
    elements.append(surface.n_elements)
    translation.append(np.abs(diagonal[:3] / (6 * np.pi) - 1).max())
    rotation.append(np.abs(diagonal[3:] / (8 * np.pi) - 1).max())

fig, ax = plt.subplots(figsize=(3.4, 2.8), layout="constrained")
ax.loglog(elements, translation, "o-", label="translation")
ax.loglog(elements, rotation, "s-", label="rotation")
ax.set_xlabel(r"elements $N$")
ax.set_ylabel(r"relative error of $\mathrm{diag}\,R$")
ax.legend(frameon=False)
plt.show()
