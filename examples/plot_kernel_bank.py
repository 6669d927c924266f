"""
The Mexican-hat filter bank and its frame bounds
================================================

The GSGW evaluates a scaling function :math:`h` and wavelets :math:`g(t\\,\\cdot)` at the
eigenvalues of each shape. This example draws them for one level and shows how the
resolution level fills the band between :math:`\\lambda_{\\min}/2` and
:math:`\\lambda_{\\max}/2` (the curves of the paper's kernel figure).
"""

# %%
# One level
# ---------
#
# :func:`~sklearn_gsgw.descriptors.kernels.filter_bank` returns :math:`h(x)` in row 0 and
# :math:`g(t_s x)` for the level's scales :math:`t_1 > \dots > t_L` in the other rows;
# :func:`~sklearn_gsgw.descriptors.kernels.frame_bounds` samples the frame bounds
# :math:`\mathsf A = \min G` and :math:`\mathsf B = \max G` of
# :math:`G(x) = h(x)^2 + \sum_s g(t_s x)^2`.

import matplotlib.pyplot as plt
import numpy as np

from sklearn_gsgw.descriptors.kernels import filter_bank, frame_bounds, gsgw_scales

lambda_max = 1.0                  # the scales follow each shape's own lambda_k
x = np.linspace(0.0, lambda_max, 1000)

fig, axes = plt.subplots(1, 3, figsize=(10, 3.2), sharey=True, layout="constrained")
for ax, level in zip(axes, (1, 5, 15), strict=True):
    bank = filter_bank(x, lambda_max, level)
    low, high = frame_bounds(x, lambda_max, level)
    ax.plot(x, bank[0], color="k", lw=2, label="h")
    ax.plot(x, bank[1:].T, lw=1)
    ax.plot(x, np.sum(bank**2, axis=0), color="C3", ls="--", label="G")
    ax.set_title(f"level {level}: A = {low:.3f}, B = {high:.3f}")
    ax.set_xlabel(r"$\lambda / \lambda_{\max}$")
axes[0].legend()
plt.show()

# %%
# The scales
# ----------
#
# Every level spans the same band, from :math:`t_1 = 2/\lambda_{\min} = 2\cdot 20/\lambda_{\max}`
# down to :math:`2/\lambda_{\max}`; a higher level samples it more finely, and levels share
# their end scales.

for level in (1, 2, 3, 5):
    print(f"level {level}:", np.round(gsgw_scales(lambda_max, level), 3))
