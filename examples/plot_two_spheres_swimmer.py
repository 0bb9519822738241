"""
A dense two-sphere swimmer over one period
==========================================

The paper's two spheres on a line (beta = 2, eps = 0.1) at a coarse mesh: the
body-frame velocity :math:`U_z(t)` over one period in the Stokes limit and at
finite :math:`Re_p`.  The Stokes-limit mean is zero (the scallop theorem); the
body's inertia leaves a small net velocity, the first-order slope
:math:`d\\langle U_z\\rangle/dRe_p` times :math:`Re_p`.
"""
import matplotlib.pyplot as plt

from bem import swim
from validation.paper_swimmers import two_spheres

if __name__ == "__main__":  # the towed solves run in worker processes
    result = swim(two_spheres(re_p=0.5, subdivisions=1).swimmer, samples=16)
    print(result)
    t = result.finite.times / result.period
    fig, ax = plt.subplots(figsize=(3.4, 2.6), layout="constrained")
    ax.plot(t, result.stokes.v[:, 2], "o-", label=r"Stokes limit")
    ax.plot(t, result.finite.v[:, 2], "s--", label=rf"$Re_p = {result.re_p:g}$")
    ax.set_xlabel(r"$t / T$")
    ax.set_ylabel(r"$U_z$ (length/time)")
    ax.legend(frameon=False)
    plt.show()
