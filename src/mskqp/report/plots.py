"""Figures of one case's results, as matplotlib figures (the ``[plot]`` extra).

:func:`forces_figure` is the benchmark description's Fig. 8: activation, MTU force,
CE force and PE force of every MTU over time. :func:`kinematics_figure` shows the
muscle state: l_MT, l_M/l0, pennation α, f_l and f_v, and the driven joint angles.
Each MTU keeps one colour, line style and marker in every panel, so that MTUs whose
curves coincide (two inactive ones at 0, two with the same path) both stay visible;
markers of different MTUs sit on different frames. The passive-force panel, when its
MTUs' peaks span more than a decade (case 5: 3.9 N against 0.17 N), is drawn on a
symmetric log scale, linear near 0. Figures are built without pyplot, so no display
is needed; pass a ``fig`` made by ``pyplot.figure()`` to show one in a window.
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
# panels drawn on a symmetric log scale when their MTUs' peaks spread (small passive forces)
_LOG_WHEN_SPREAD = ("F_PE",)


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


LINE_STYLES = ("-", "--", "-.", ":")
MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")
ANGLE_MARKERS = ("x", "+", "1", "2")
MARKS_PER_LINE = 8
SPREAD = 10.0  # peaks spanning more than this factor: a symmetric log scale


def mtu_styles(n: int, frames: int) -> list[dict[str, Any]]:
    """Line keywords per MTU: colour, line style, marker, and marker frames that no other
    MTU's markers share (each MTU's marks start at its own offset)."""
    step = max(frames // MARKS_PER_LINE, 1)
    return [{"color": c, "ls": LINE_STYLES[i % len(LINE_STYLES)],
             "marker": MARKERS[i % len(MARKERS)], "ms": 4.5, "lw": 1.6,
             "markevery": (i * step // max(n, 1), step)}
            for i, c in enumerate(mtu_colours(n))]


def _scale(ax, curves: list[np.ndarray]) -> None:
    """A symmetric log y axis when the curves' nonzero peaks span more than ``SPREAD``,
    linear below a tenth of the smallest peak, so that small curves stay readable."""
    peaks = [float(np.nanmax(np.abs(y))) for y in curves if np.any(np.isfinite(y))]
    peaks = [v for v in peaks if v > 0]
    if len(peaks) < 2 or max(peaks) <= SPREAD * min(peaks):
        return
    threshold = 10.0 ** (np.floor(np.log10(min(peaks))) - 1)
    ax.set_yscale("symlog", linthresh=threshold, linscale=0.5)
    ax.set_ylabel(f"{ax.get_ylabel()} (log above {threshold:g})")


def _panels(data: "CaseSeries | Result", panels, title: str, fig: "Figure | None",
            shape: tuple[int, int], mtus: list[str] | None, angles: bool = False) -> "Figure":
    s = _series(data)
    _, Figure = _matplotlib()
    names = mtus or s.mtu_names
    unknown = [n for n in names if n not in s.mtu_names]
    if unknown:
        raise MskqpError(f"case {s.case} has no MTU {', '.join(unknown)}; "
                         f"its MTUs: {', '.join(s.mtu_names)}")
    styles = dict(zip(s.mtu_names, mtu_styles(len(s.mtu_names), len(s.t))))
    size = (4.2 * shape[1], 3.0 * shape[0] + 0.6)  # inches
    if fig is None:
        fig = Figure(figsize=size)
    else:
        fig.set_size_inches(*size)
    axes = fig.subplots(*shape, sharex=True, squeeze=False).ravel()
    for k, (ax, (quantity, label)) in enumerate(zip(axes, panels)):
        curves = [_SCALE.get(quantity, lambda v: v)(s.values[quantity][:, s.mtu_names.index(n)])
                  for n in names]
        for name, y in zip(names, curves):
            ax.plot(s.t, y, label=name, **styles[name])
        ax.set_ylabel(label)
        if quantity in _LOG_WHEN_SPREAD:
            _scale(ax, curves)
        ax.set_title(f"({chr(ord('a') + k)})", loc="left", fontsize=10)  # as in Fig. 8
        ax.grid(True, alpha=0.3)
    used = len(panels)
    if angles and s.coordinates and used < len(axes):
        _angle_panel(axes[used], s, chr(ord("a") + used))
        used += 1
    for ax in axes[used:]:
        ax.set_axis_off()
    cols = shape[1]
    for k, ax in enumerate(axes[:used]):
        if k + cols >= used:  # nothing drawn below it: label its time axis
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


def _angle_panel(ax, s: CaseSeries, letter: str) -> None:
    """The motion's joint coordinates (degrees), one line each, with their own legend."""
    names = list(s.coordinates)
    step = max(len(s.t) // MARKS_PER_LINE, 1)
    for i, name in enumerate(names):  # greys and their own markers: no MTU's colour
        ax.plot(s.t, np.degrees(s.coordinates[name]), label=name,
                color=str(0.55 * i / max(len(names) - 1, 1)),
                ls=LINE_STYLES[i % len(LINE_STYLES)], marker=ANGLE_MARKERS[i % len(ANGLE_MARKERS)],
                ms=5, lw=1.6, markevery=(i * step // len(names), step))
    ax.set_ylabel("joint angle θ [°]")
    ax.set_title(f"({letter})", loc="left", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, frameon=False)


def forces_figure(data: "CaseSeries | Result", fig: "Figure | None" = None,
                  mtus: list[str] | None = None) -> "Figure":
    """Activation, MTU, CE and PE force of every MTU (or of ``mtus``) over time (Fig. 8)."""
    return _panels(data, FORCE_PANELS, "activation and forces", fig, (2, 2), mtus)


def kinematics_figure(data: "CaseSeries | Result", fig: "Figure | None" = None,
                      mtus: list[str] | None = None) -> "Figure":
    """l_MT, l_M/l0, α, f_l and f_v of every MTU (or of ``mtus``) over time, and the
    motion's joint angles."""
    return _panels(data, KINEMATICS_PANELS, "muscle kinematics and joint angles", fig, (3, 2),
                   mtus, angles=True)
