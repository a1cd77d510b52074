"""Figures of one case's results, as matplotlib figures (the ``[plot]`` extra).

:func:`forces_figure` is the benchmark description's Fig. 8: activation, MTU force,
CE force and PE force of every MTU over time. :func:`kinematics_figure` shows the
muscle state: l_MT, l_M/l0, pennation α, f_l and f_v. Each MTU keeps one colour in
every panel. Figures are built without pyplot, so no display is needed; pass a
``fig`` made by ``pyplot.figure()`` to show one in a window.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import MskqpError
from .series import CaseSeries, series_of

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..pipeline.result import Result

INSTALL_HINT = "install the plotting extra: pip install 'mskqp[plot]'"

# (quantity, axis label) of each panel
FORCE_PANELS = (("a", "activation a [-]"), ("F_MT", "MTU force F_MT [N]"),
                ("F_CE", "CE force F_CE [N]"), ("F_PE", "PE force F_PE [N]"))
KINEMATICS_PANELS = (("l_MT", "MTU length l_MT [m]"), ("l_M/l0", "fibre length l_M/l0 [-]"),
                     ("alpha", "pennation angle α [°]"), ("f_l", "force-length f_l [-]"),
                     ("f_v", "force-velocity f_v [-]"))
_SCALE = {"alpha": np.degrees}  # shown in degrees, stored in rad


def _matplotlib() -> Any:
    try:
        import matplotlib
        from matplotlib.figure import Figure
    except ImportError:
        raise MskqpError(f"plotting needs matplotlib: {INSTALL_HINT}") from None
    return matplotlib, Figure


def _series(data: "CaseSeries | Result") -> CaseSeries:
    return data if isinstance(data, CaseSeries) else series_of(data)


def mtu_colours(n: int) -> list:
    """One distinct colour per MTU (tab10, then tab20 for more than ten)."""
    matplotlib, _ = _matplotlib()
    cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _panels(data: "CaseSeries | Result", panels, title: str, fig: "Figure | None",
            shape: tuple[int, int], mtus: list[str] | None) -> "Figure":
    s = _series(data)
    _, Figure = _matplotlib()
    names = mtus or s.mtu_names
    unknown = [n for n in names if n not in s.mtu_names]
    if unknown:
        raise MskqpError(f"case {s.case} has no MTU {', '.join(unknown)}; "
                         f"its MTUs: {', '.join(s.mtu_names)}")
    colours = dict(zip(s.mtu_names, mtu_colours(len(s.mtu_names))))
    size = (4.2 * shape[1], 3.0 * shape[0] + 0.6)  # inches
    if fig is None:
        fig = Figure(figsize=size)
    else:
        fig.set_size_inches(*size)
    axes = fig.subplots(*shape, sharex=True, squeeze=False).ravel()
    for k, (ax, (quantity, label)) in enumerate(zip(axes, panels)):
        for i, name in enumerate(names):
            y = s.values[quantity][:, s.mtu_names.index(name)]
            # later lines thinner, so that one lying on another (equal paths) still shows
            ax.plot(s.t, _SCALE.get(quantity, lambda v: v)(y), color=colours[name], label=name,
                    lw=2.6 - 1.4 * i / max(len(names) - 1, 1))
        ax.set_ylabel(label)
        ax.set_title(f"({chr(ord('a') + k)})", loc="left", fontsize=10)  # as in Fig. 8
        ax.grid(True, alpha=0.3)
    for ax in axes[len(panels):]:
        ax.set_axis_off()
    cols = shape[1]
    for k, ax in enumerate(axes[:len(panels)]):
        if k + cols >= len(panels):  # nothing drawn below it: label its time axis
            ax.set_xlabel("time t [s]")
            ax.tick_params(labelbottom=True)
    for ax, (quantity, _) in zip(axes, panels):
        if quantity != "a" or ax.get_ylim()[1] > 1.05:
            continue
        ax.set_ylim(-0.02, 1.02)  # activations are bounded to [0, 1]
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 8), frameon=False,
               bbox_to_anchor=(0.5, 1.0 - 0.25 / fig.get_figheight()))
    failed = f"; {s.failed_frames} failed frames left blank" if s.failed_frames else ""
    fig.suptitle(f"{s.case}: {title}{failed}", y=1.0 - 0.02 / fig.get_figheight(), fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.55 / fig.get_figheight()))
    return fig


def forces_figure(data: "CaseSeries | Result", fig: "Figure | None" = None,
                  mtus: list[str] | None = None) -> "Figure":
    """Activation, MTU, CE and PE force of every MTU (or of ``mtus``) over time (Fig. 8)."""
    return _panels(data, FORCE_PANELS, "activation and forces", fig, (2, 2), mtus)


def kinematics_figure(data: "CaseSeries | Result", fig: "Figure | None" = None,
                      mtus: list[str] | None = None) -> "Figure":
    """l_MT, l_M/l0, α, f_l and f_v of every MTU (or of ``mtus``) over time."""
    return _panels(data, KINEMATICS_PANELS, "muscle kinematics", fig, (3, 2), mtus)
