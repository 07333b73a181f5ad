"""Exercise 4's figure and the numbers its text prints: the estimated wrench over a flight.

>>> format_vector([0.5, 0.5, -2.4525, -1e-10], 5)
'0.5, 0.5, -2.4525, 0'
"""
import numpy as np

from multirotor_lib.physics.estimation import CHANNELS, WrenchEstimate


def plot_wrench(t, estimates, *, truth=None, truth_label="to estimate", title=None, axes=None):
    """The homework's figure: the six channels of each estimate over time, with the applied wrench dashed.

    ``estimates``: dict label -> (N, 6) array (or :class:`~multirotor_lib.physics.estimation.WrenchEstimate`);
    ``truth`` (N, 6), e.g. :func:`~multirotor_lib.physics.estimation.reference_wrench`, drawn black dashed when
    given. Returns the figure.
    """
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True, constrained_layout=True)
    else:
        fig = np.ravel(axes)[0].figure
    axes = np.ravel(axes)
    for label, w in estimates.items():
        w = w.wrench if isinstance(w, WrenchEstimate) else np.asarray(w)
        for j, ax in enumerate(axes):
            ax.plot(t, w[:, j], lw=1.2, label=label)
    if truth is not None:
        for j, ax in enumerate(axes):
            ax.plot(t, truth[:, j], "k--", lw=1.0, label=truth_label)
    for j, ax in enumerate(axes):
        ax.set_title(CHANNELS[j])
        ax.grid(True, alpha=0.3)
        if j >= 3:
            ax.set_xlabel("t [s]")
    axes[0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    return fig


def format_vector(v, digits=4):
    """``v`` as comma-separated numbers of ``digits`` significant digits, for text printed from the data;
    an entry below 1e-6 of the largest is rounding and shown as ``0``.

    >>> format_vector([0.5, 0.5, -2.4525, -1e-10], 5)
    '0.5, 0.5, -2.4525, 0'
    """
    values = np.asarray(v, dtype=float).ravel()
    scale = float(np.max(np.abs(values))) if values.size else 0.0
    return ", ".join(f"{0.0 if abs(x) <= 1e-6 * scale else x:.{digits}g}" for x in values)
