"""pyfusion live PORT: the board's attitude, live (matplotlib).

A 3-D view of the board (body to earth: east, north, up) and the roll,
pitch and heading of the last seconds, redrawn as the board's attitude
frames arrive; the title shows the status and the flags the filter
reports (at rest, acceleration set aside, magnetic disturbance). Close the
window or press Ctrl-C to stop; --save writes the last picture to a file.

PORT is a serial device or any pyserial URL. Needs matplotlib and pyserial
(pip install matplotlib pyserial; in a clone, pip install '.[plot,device]').
"""
from __future__ import annotations

import argparse
import collections
import math
import sys
import time
from typing import Any, Deque, List, Optional, Sequence, Tuple

import numpy as np

from . import link
from .quat import heading, quat_to_euler

# PF_FUSION_FLAG_* bits the title names
FLAGS = ((8, "at rest"), (16, "acceleration set aside"), (32, "magnetic disturbance"))

# the board as a box, x forward (the long side), y left, z up, in cm
_BOX = np.array([[x, y, z] for x in (-3.0, 3.0) for y in (-2.0, 2.0) for z in (-0.4, 0.4)])
_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
_COLOURS = ("#9aa5b1", "#2f6db5", "#9aa5b1", "#9aa5b1", "#c0392b", "#9aa5b1")


def _rot(q: Any) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class LiveView:
    """The figure: update() it with link.Attitude messages."""

    def __init__(self, history_s: float = 10.0, rate_hz: float = 200.0, fig: Any = None) -> None:
        import matplotlib.pyplot as plt
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
        self.plt = plt
        self.fig = fig or plt.figure(figsize=(11, 5.5))
        self.ax3 = self.fig.add_subplot(1, 2, 1, projection="3d")
        self.axes = [self.fig.add_subplot(3, 2, 2 * k + 2) for k in range(3)]
        self.n_max = max(10, int(history_s * rate_hz))
        self.t: Deque[float] = collections.deque(maxlen=self.n_max)
        self.rph: Deque[Tuple[float, float, float]] = collections.deque(maxlen=self.n_max)
        ax = self.ax3
        for a in "xyz":
            getattr(ax, f"set_{a}lim")(-4, 4)
        ax.set_xlabel("east")
        ax.set_ylabel("north")
        ax.set_zlabel("up")
        self.box = Poly3DCollection([], facecolors=_COLOURS, edgecolors="k", linewidths=0.5,
                                    alpha=0.9)
        ax.add_collection3d(self.box)
        (self.nose,) = ax.plot([0, 0], [0, 0], [0, 0], color="#c0392b", lw=2)
        self.lines = []
        for axis, label in zip(self.axes, ("roll", "pitch", "heading")):
            (ln,) = axis.plot([], [], lw=1.2)
            axis.set_ylabel(f"{label} (deg)")
            axis.grid(True, alpha=0.3)
            self.lines.append(ln)
        self.axes[0].set_ylim(-180, 180)
        self.axes[1].set_ylim(-90, 90)
        self.axes[2].set_ylim(0, 360)
        self.axes[2].set_xlabel("time (s)")
        self.frames = 0
        self.last: Any = None
        self._draw_body(np.array([1.0, 0.0, 0.0, 0.0]))

    def _draw_body(self, q: Any) -> None:
        v = _BOX @ _rot(q).T
        self.box.set_verts([[v[i] for i in f] for f in _FACES])
        nose = _rot(q) @ np.array([4.5, 0.0, 0.0])
        self.nose.set_data_3d([0, nose[0]], [0, nose[1]], [0, nose[2]])

    def update(self, attitudes: Sequence[Any]) -> int:
        """Adds attitude messages and redraws; returns how many were added."""
        if not attitudes:
            return 0
        q = np.array([a.q for a in attitudes], dtype=np.float64)
        e = quat_to_euler(q, degrees=True)
        h = np.atleast_1d(heading(q, degrees=True))
        for a, ei, hi in zip(attitudes, e, h):
            self.t.append(a.t_us * 1e-6)
            self.rph.append((ei[0], ei[1], hi))
        self.last = attitudes[-1]
        self.frames += len(attitudes)
        self._draw_body(q[-1])
        t = np.fromiter(self.t, float)
        rph = np.array(self.rph)
        for k, ln in enumerate(self.lines):
            ln.set_data(t, rph[:, k])
            self.axes[k].set_xlim(t[0], max(t[-1], t[0] + 1e-3))
        flags = [name for bit, name in FLAGS if self.last.flags & bit]
        r, p, hd = rph[-1]
        self.fig.suptitle(f"roll {r:+6.1f}  pitch {p:+6.1f}  heading {hd:5.1f} deg   "
                          f"status {self.last.status}" + (f"   [{', '.join(flags)}]"
                                                           if flags else ""))
        self.fig.canvas.draw_idle()
        return len(attitudes)


def run(port: Any, seconds: Optional[float] = None, frames: Optional[int] = None,
        save: Optional[str] = None, interactive: bool = True, history_s: float = 10.0) -> Any:
    """Streams attitude from an open link.Port into a LiveView until the
    window closes, seconds of wall time pass or frames attitudes arrived.
    Returns the view."""
    port.send(link.CMD_STREAM, link.stream_command(raw=False, attitude=True))
    view = LiveView(history_s)
    t_end = None if seconds is None else time.monotonic() + seconds
    try:
        while True:
            atts = [link.parse_attitude(f.payload) for f in port.read()
                    if f.type == link.MSG_ATTITUDE]
            view.update(atts)
            if interactive:
                view.plt.pause(0.03)
                if not view.plt.fignum_exists(view.fig.number):
                    break
            elif not atts and frames is not None:
                break                               # a replayed stream has ended
            if frames is not None and view.frames >= frames:
                break
            if t_end is not None and time.monotonic() > t_end:
                break
    except KeyboardInterrupt:
        pass
    if save:
        view.fig.savefig(save, dpi=80)
    return view


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="pyfusion live",
                                description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("port", help="serial port or pyserial URL")
    p.add_argument("--baud", type=int, default=link.BAUD, help=f"default {link.BAUD}")
    p.add_argument("--seconds", type=float, help="stop after this many seconds")
    p.add_argument("--history", type=float, default=10.0, help="seconds of traces shown")
    p.add_argument("--save", help="write the last picture to this file (PNG, PDF, ...)")
    p.add_argument("--headless", action="store_true",
                   help="no window (matplotlib's Agg backend); use with --save")
    args = p.parse_args(argv)
    try:
        import matplotlib
        if args.headless:
            matplotlib.use("Agg")
    except ImportError:
        print("live: needs matplotlib (pip install matplotlib; in a clone, pip install '.[plot]')",
              file=sys.stderr)
        return 2
    try:
        port = link.Port(args.port, args.baud)
    except link.LinkError as exc:
        print(f"live: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # pyserial's SerialException and OSError
        print(f"live: cannot open {args.port}: {exc}", file=sys.stderr)
        return 1
    try:
        view = run(port, args.seconds, None, args.save, not args.headless, args.history)
    finally:
        port.close()
    print(f"live: {view.frames} attitudes shown; {port.decoder.crc_errors} CRC errors, "
          f"{port.decoder.lost} lost", file=sys.stderr)
    return 0 if view.frames or not math.isfinite(args.seconds or math.inf) else 1


if __name__ == "__main__":
    sys.exit(main())
