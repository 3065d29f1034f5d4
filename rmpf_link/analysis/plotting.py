"""The paper's figures (Figs. 3-8) from a flight log, as PNG; the drawing functions the experiments reuse.

Figures written by :func:`plot_log` (each a PNG in the output directory; ``rmpf-link plot``):
- ``trajectories.png``: vehicle, target estimate, p_d (and the true target if a truth file is
  given), north up: east on x, north on y, equal aspect (Figs. 3, 5, 7);
- ``error.png``: ‖e_v‖ against time, e_v of eq. (6) (Figs. 4, 6, 8, top); with truth, also the target
  estimate's position error;
- ``commands.png``: v_f and ω commands of (8)/(17), before saturation and as sent, with the limits
  from the header's ``controller.limits`` (Remark III.3);
- ``fosm.png``: the FOSM term w_v of (9)/(14);
- ``disturbances.png``: the observer estimates d̂_v (N, E) and d̂_ω of (15), (16);
- ``path_progress.png``: γ̇ and g_err of (5)/(20);
- ``state.png``: the daemon's state (a step plot) and the target link's counters.

Time plots shade the states in which the daemon does not stream (grey), ``TARGET_LOST``
(orange: streaming on the fallback) and ``COASTING`` (cyan: streaming on the prediction). The truth file (default ``LOGDIR/truth.jsonl`` if
present; :func:`~rmpf_link.analysis.series.read_truth`) is skipped if absent or unreadable.

The drawing functions take a matplotlib ``Axes`` and arrays so the lockstep experiments reuse
them (:func:`plot_error_comparison` draws Fig. 9). matplotlib is imported only when a figure is
made (Agg canvas, no pyplot, no display).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rmpf_link.analysis.series import (
    TRUTH_NAME,
    Limits,
    LogError,
    LogSeries,
    estimate_error,
    read_truth,
    series_from_ticks,
    state_spans,
)
from rmpf_link.daemon.flightlog import FLIGHT_LOG_NAME, read_flight_log

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

STATE_ORDER = ("DISCONNECTED", "STANDBY", "HOLDING", "TARGET_LOST", "COASTING", "ENGAGED")
_SHADE = {
    "off": ("0.6", 0.25, "not streaming"),
    "TARGET_LOST": ("tab:orange", 0.2, "TARGET_LOST (fallback)"),
    "COASTING": ("tab:cyan", 0.15, "COASTING (prediction)"),
}
_AXIS_NAMES = ("N", "E", "D")


# ----------------------------------------------------------------------------- drawing on an Axes


def shade_states(ax: Axes, t_s: np.ndarray, states: Sequence[str]) -> None:
    """Grey bands where the daemon does not stream, orange where it streams on the fallback, cyan on the prediction."""
    labelled: set[str] = set()
    for start, end, state in state_spans(t_s, states):
        key = None if state == "ENGAGED" else (state if state in ("TARGET_LOST", "COASTING") else "off")
        if key is None or end <= start:
            continue
        color, alpha, label = _SHADE[key]
        ax.axvspan(start, end, color=color, alpha=alpha, lw=0, label=None if key in labelled else label)
        labelled.add(key)


def plot_trajectories(
    ax: Axes,
    vehicle_ned_m: np.ndarray,
    target_ned_m: np.ndarray,
    p_d_ned_m: np.ndarray,
    truth_ned_m: np.ndarray | None = None,
) -> None:
    """North-up plan view (east on x, north on y, equal aspect) of vehicle, target and p_d."""
    for xy, style, label in (
        (p_d_ned_m, dict(color="tab:green", lw=1.0, ls="--"), "$p_d$"),
        (target_ned_m, dict(color="tab:red", lw=1.2), "target (estimate)"),
        (truth_ned_m, dict(color="k", lw=0.8, ls=":"), "target (truth)"),
        (vehicle_ned_m, dict(color="tab:blue", lw=1.4), "vehicle"),
    ):
        if xy is None or not np.any(np.isfinite(xy[:, 0]) & np.isfinite(xy[:, 1])):
            continue
        ax.plot(xy[:, 1], xy[:, 0], label=label, **style)
        first, last = _first_last_finite(xy)
        ax.plot(xy[first, 1], xy[first, 0], "o", color=style["color"], ms=4)
        ax.plot(xy[last, 1], xy[last, 0], "s", color=style["color"], ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small", title="o start, ■ end", title_fontsize="x-small")


def plot_error(ax: Axes, t_s: np.ndarray, e_norm_m: np.ndarray, label: str = r"$\|e_v\|$", **style: Any) -> None:
    """‖e_v‖ of (6) against time."""
    ax.plot(t_s, e_norm_m, label=label, **style)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("MPF error [m]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)


def plot_command(
    ax: Axes,
    t_s: np.ndarray,
    raw: np.ndarray,
    sent: np.ndarray,
    name: str,
    unit: str,
    lower: float | None,
    upper: float | None,
) -> None:
    """One command channel before saturation and as sent, with its limits (Remark III.3)."""
    ax.plot(t_s, raw, color="0.55", lw=0.8, label=f"{name} raw")
    ax.plot(t_s, sent, color="tab:blue", lw=1.0, label=f"{name} sent")
    for value in (lower, upper):
        if value is not None:
            ax.axhline(value, color="tab:red", ls="--", lw=0.8)
    if lower is not None or upper is not None:
        ax.plot([], [], color="tab:red", ls="--", lw=0.8, label="limits")
    ax.set_ylabel(f"{name} [{unit}]")
    ax.grid(True, alpha=0.3)


def plot_components(ax: Axes, t_s: np.ndarray, values: np.ndarray, names: Sequence[str], unit: str) -> None:
    """Each column of ``values`` against time."""
    for k in range(values.shape[1]):
        ax.plot(t_s, values[:, k], lw=0.9, label=names[k] if k < len(names) else f"[{k}]")
    ax.set_ylabel(unit)
    ax.grid(True, alpha=0.3)


def plot_state(ax: Axes, t_s: np.ndarray, states: Sequence[str]) -> None:
    """The daemon's state as a step plot over the known states."""
    order = list(STATE_ORDER) + sorted(set(states) - set(STATE_ORDER))
    level = np.array([order.index(s) for s in states], dtype=float)
    ax.step(t_s, level, where="post", color="tab:purple", lw=1.2)
    ax.set_yticks(range(len(order)), order)
    ax.set_ylim(-0.5, len(order) - 0.5)
    ax.grid(True, alpha=0.3)


# ----------------------------------------------------------------------------- figures


def plot_error_comparison(series: Mapping[str, tuple[np.ndarray, np.ndarray]], path: Path | str) -> Path:
    """Fig. 9: ‖e‖ against time for several controllers, ``{label: (t_s, e_m)}``, saved as PNG."""
    fig, ax = _figure()
    for label, (t_s, e_m) in series.items():
        plot_error(ax, np.asarray(t_s, dtype=float), np.asarray(e_m, dtype=float), label=label, lw=1.0)
    ax.set_title("MPF error: nominal MPF and robust MPF schemes")
    values = np.concatenate([np.asarray(e, dtype=float) for _, e in series.values()])
    values = values[np.isfinite(values) & (values > 0)]
    if values.size and np.max(values) > 20.0 * np.median(values):  # a transient would hide the steady state
        ax.set_yscale("log")
        ax.set_ylim(max(float(np.percentile(values, 0.5)), 1e-3) * 0.8, float(np.max(values)) * 1.3)
    ax.legend(loc="upper right")
    return _save(fig, Path(path))


def plot_log(
    log_dir: Path | str, out_dir: Path | str, truth_path: Path | str | None = None, source: str = "auto"
) -> list[Path]:
    """Draw every figure of a flight log into ``out_dir``; the PNG paths written.

    ``truth_path`` defaults to ``log_dir/truth.jsonl`` if that exists. ``source`` picks the log:
    ``jsonl`` (``flight.jsonl``), ``mcap`` (``flight.mcap`` and later ``flight-N.mcap``, rebuilt by
    :func:`~rmpf_link.viewing.recording.ticks_from_mcap`: no link counters), or ``auto`` (the
    JSON lines if present, else the MCAP). Raises :class:`LogError` for a missing, empty or
    invalid log.
    """
    log_dir = Path(log_dir)
    flight = log_dir / FLIGHT_LOG_NAME
    if not log_dir.is_dir():
        raise LogError(f"{log_dir}: not a directory")
    if source == "mcap" or (source == "auto" and not flight.is_file()):
        from rmpf_link.viewing.recording import MCAP_NAME, recordings, ticks_from_mcap

        paths = recordings(log_dir)
        if not paths:
            raise LogError(f"{log_dir}: no {MCAP_NAME} in it" if source == "mcap" else f"{log_dir}: no {FLIGHT_LOG_NAME} nor {MCAP_NAME} in it")
        try:
            header, ticks = ticks_from_mcap(paths)
        except (ValueError, OSError) as exc:
            raise LogError(f"{paths[0]}: {exc}") from None
        flight = paths[0]
    elif not flight.is_file():
        raise LogError(f"{log_dir}: no {FLIGHT_LOG_NAME} in it")
    else:
        try:
            header, ticks, _events = read_flight_log(flight)
        except (ValueError, OSError) as exc:
            raise LogError(f"{flight}: {exc}") from None
    if not ticks:
        raise LogError(f"{flight}: no tick records")
    s = series_from_ticks(ticks)
    limits = Limits.from_config((header or {}).get("config"))
    truth = _load_truth(Path(truth_path) if truth_path is not None else log_dir / TRUTH_NAME, truth_path is not None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    title = _title(header, log_dir)
    drawers: list[tuple[str, Callable[[LogSeries], Figure]]] = [
        ("trajectories.png", lambda s: _fig_trajectories(s, truth)),
        ("error.png", lambda s: _fig_error(s, truth)),
        ("commands.png", lambda s: _fig_commands(s, limits)),
        ("fosm.png", _fig_fosm),
        ("disturbances.png", _fig_disturbances),
        ("path_progress.png", _fig_path_progress),
        ("state.png", _fig_state),
    ]
    written = []
    for name, draw in drawers:
        fig = draw(s)
        fig.suptitle(f"{fig.get_suptitle()}  ({title})" if fig.get_suptitle() else title, fontsize="medium")
        written.append(_save(fig, out / name))
    return written


def _fig_trajectories(s: LogSeries, truth: tuple[np.ndarray, np.ndarray] | None) -> Figure:
    fig, ax = _figure(size=(7.0, 7.0))
    plot_trajectories(ax, s.vehicle_ned_m, s.target_ned_m, s.p_d_ned_m, truth[1] if truth else None)
    ax.set_title("Trajectories (north up)")
    return fig


def _fig_error(s: LogSeries, truth: tuple[np.ndarray, np.ndarray] | None) -> Figure:
    fig, ax = _figure()
    plot_error(ax, s.t_s, s.e_norm_m, color="tab:blue", lw=1.0)
    if truth is not None:
        est_err = estimate_error(s, truth)
        if est_err is not None:
            ax.plot(s.t_s, est_err, color="tab:red", lw=0.8, alpha=0.8, label="target estimate error vs truth")
    shade_states(ax, s.t_s, s.state)
    ax.set_title(r"MPF error $\|e_v\|$ (eq. 6)")
    ax.legend(loc="upper right", fontsize="small")
    return fig


def _fig_commands(s: LogSeries, lim: Limits) -> Figure:
    m = max(s.u_raw.shape[1], s.u_sent.shape[1], 2)
    raw, sent = _pad(s.u_raw, m), _pad(s.u_sent, m)
    if m == 2:
        channels = [("ω", -1, lim.yaw_rate_max_rad_s)]
    else:
        channels = [
            ("ω_x", 1, lim.roll_rate_max_rad_s),
            ("ω_y", 2, lim.pitch_rate_max_rad_s),
            ("ω_z", 3, lim.yaw_rate_max_rad_s),
        ]
    fig, axes = _figure(rows=1 + len(channels))
    plot_command(axes[0], s.t_s, raw[:, 0], sent[:, 0], "$v_f$", "m/s", lim.speed_min_m_s, lim.speed_max_m_s)
    for ax, (name, k, bound) in zip(axes[1:], channels):
        plot_command(
            ax, s.t_s, raw[:, k], sent[:, k], f"${name}$".replace("ω", r"\omega"), "rad/s",
            -bound if bound is not None else None, bound,
        )
    for ax in axes:
        shade_states(ax, s.t_s, s.state)
        ax.legend(loc="upper right", fontsize="x-small", ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Velocity commands (eq. 8 / 17) and actuation limits")
    return fig


def _fig_fosm(s: LogSeries) -> Figure:
    fig, ax = _figure()
    n = s.w_v.shape[1]
    plot_components(ax, s.t_s, s.w_v, [f"$w_{{v,{i + 1}}}$" for i in range(n)], r"$w_v$ [m/s]")
    shade_states(ax, s.t_s, s.state)
    ax.set_xlabel("time [s]")
    ax.set_title("FOSM term $w_v$ (eq. 9 / 14)")
    ax.legend(loc="upper right", fontsize="small")
    return fig


def _fig_disturbances(s: LogSeries) -> Figure:
    fig, (ax_v, ax_w) = _figure(rows=2)
    n = s.d_v_hat_ned_m_s.shape[1]
    plot_components(ax_v, s.t_s, s.d_v_hat_ned_m_s, [rf"$\hat d_{{v,{c}}}$" for c in _AXIS_NAMES[:n]], "m/s")
    plot_components(ax_w, s.t_s, s.d_w_hat_rad_s[:, None], [r"$\hat d_\omega$"], "rad/s")
    for ax in (ax_v, ax_w):
        shade_states(ax, s.t_s, s.state)
        ax.legend(loc="upper right", fontsize="small")
    ax_w.set_xlabel("time [s]")
    fig.suptitle("Disturbance estimates (eqs. 15, 16)")
    return fig


def _fig_path_progress(s: LogSeries) -> Figure:
    fig, (ax_g, ax_e) = _figure(rows=2)
    plot_components(ax_g, s.t_s, s.gamma_dot_m_s[:, None], [r"$\dot\gamma$"], "m/s")
    plot_components(ax_e, s.t_s, s.g_err_m_s[:, None], [r"$g_{err}$"], "m/s")
    for ax in (ax_g, ax_e):
        shade_states(ax, s.t_s, s.state)
        ax.legend(loc="upper right", fontsize="small")
    ax_e.set_xlabel("time [s]")
    fig.suptitle(r"Path progress $\dot\gamma$ and correction $g_{err}$ (eqs. 5, 20)")
    return fig


def _fig_state(s: LogSeries) -> Figure:
    fig, (ax_s, ax_l) = _figure(rows=2)
    plot_state(ax_s, s.t_s, s.state)
    shade_states(ax_s, s.t_s, s.state)
    ax_l.plot(s.t_s, s.accepted, label="target samples accepted")
    ax_l.plot(s.t_s, s.rejected, label="rejected")
    ax_l.plot(s.t_s, s.lost_seq, label="lost (sequence gaps)")
    ax_l.set_ylabel("count")
    ax_l.grid(True, alpha=0.3)
    ax_l.legend(loc="upper left", fontsize="small")
    ax_l.set_xlabel("time [s]")
    fig.suptitle("Daemon state and target link")
    return fig


# ----------------------------------------------------------------------------- helpers


def _figure(rows: int = 1, size: tuple[float, float] | None = None) -> tuple[Figure, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size or (10.0, 3.2 + 2.2 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, (axes[0] if rows == 1 else list(axes))


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _title(header: Mapping[str, Any] | None, log_dir: Path) -> str:
    law = (((header or {}).get("config") or {}).get("controller") or {}).get("law")
    return f"{log_dir.name}" + (f", law {law}" if law else "")


def _load_truth(path: Path, explicit: bool) -> tuple[np.ndarray, np.ndarray] | None:
    if not path.is_file():
        if explicit:
            print(f"rmpf-link plot: note: truth file {path} not found, skipped", file=sys.stderr)
        return None
    try:
        return read_truth(path)
    except (ValueError, OSError) as exc:
        print(f"rmpf-link plot: note: truth file skipped: {exc}", file=sys.stderr)
        return None


def _pad(a: np.ndarray, width: int) -> np.ndarray:
    if a.shape[1] >= width:
        return a
    return np.hstack([a, np.full((a.shape[0], width - a.shape[1]), np.nan)])


def _first_last_finite(xy: np.ndarray) -> tuple[int, int]:
    idx = np.flatnonzero(np.isfinite(xy[:, 0]) & np.isfinite(xy[:, 1]))
    return int(idx[0]), int(idx[-1])
