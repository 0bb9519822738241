"""
The flow around a translating sphere
====================================

The unit sphere towed along x with unit speed (mu = 1): the speed of the fluid
and its streamlines on the plane y = 0, computed from the single layer with
:func:`bem.flow.towed_flow`.  Inside the sphere the field is masked; one radius
from the surface it matches Stokes' solution to 5e-6 of the surface speed
(``tests/test_flow.py::test_sphere_flow_against_stokes``).
"""
import matplotlib.pyplot as plt
import numpy as np

import bem
import meshes
from bem.flow import plane_grid

solution = bem.resistance(meshes.sphere(1.0, 2))
grid = plane_grid(1, 0.0, (-3, 0, -3), (3, 0, 3), 61)
field = bem.towed_flow(solution, [1, 0, 0, 0, 0, 0], grid.points)


def on_plane(values):
    """(P,) values of the grid's points as a (z, x) array."""
    return np.squeeze(values.reshape(grid.shape), axis=1).T


x, z = grid.axes[0], grid.axes[2]
fig, ax = plt.subplots(figsize=(3.4, 3.0), layout="constrained")
filled = ax.contourf(x, z, on_plane(field.speed), levels=24, cmap="viridis")
ax.streamplot(x, z, on_plane(field.velocity[:, 0]), on_plane(field.velocity[:, 2]), color="white",
              linewidth=0.6, density=1.0, arrowsize=0.7)
ax.add_patch(plt.Circle((0, 0), 1.0, color="0.3"))
fig.colorbar(filled, ax=ax, label=r"$|u|$ / $U$")
ax.set_aspect("equal")
ax.set_xlabel(r"$x / a$")
ax.set_ylabel(r"$z / a$")
plt.show()
