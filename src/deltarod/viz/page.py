"""The animation as one self-contained HTML page (three.js inside, works offline), with its legend."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import limits
from ..core.files import write_text_atomic
from .drawing import animation, decorate
from .server import Server, _talking_to
from .timeline import COLOR_LEVELS, DEFAULT_FPS, FORCE_SCALE, Frames, frames, level_rgb


def _legend(fr: Frames, title: str | None) -> str:
    lines = []
    if title:
        lines.append(f"<b>{_escape(title)}</b>")
    lines.append(
        f"{len(fr)} frame{'s' if len(fr) != 1 else ''} at {fr.fps:g} fps, speed ×{fr.speed:g} (Open Controls ▸ Animations ▸ play)"
    )
    if fr.tau_max is not None:
        stops = ", ".join(
            f"rgb({int(255 * r)},{int(255 * g)},{int(255 * b)})" for r, g, b in (level_rgb(k) for k in range(0, COLOR_LEVELS, 4))
        )
        lines.append(
            f'arm torque: −{fr.tau_max:.3g} N·m <span style="display:inline-block;width:120px;height:10px;'
            f'background:linear-gradient(to right,{stops})"></span> +{fr.tau_max:.3g} N·m'
        )
    if fr.arrow is not None:
        lines.append(
            f"red arrow: rod force on the platform, {100 * fr.force_scale:.3g} cm per N (largest {_max_force(fr):.3g} N)"
        )
    body = "<br>".join(lines)
    return (
        '<div id="deltarod-legend" style="position:absolute;left:8px;top:8px;padding:4px 8px;'
        'font:12px sans-serif;color:#fff;background:rgba(0,0,0,0.45);border-radius:4px">' + body + "</div>"
    )


def _max_force(fr: Frames) -> float:
    """Largest force shown, N."""
    if fr.arrow_length is None or not fr.arrow_length.size:
        return 0.0
    return float(np.max(fr.arrow_length)) / fr.force_scale


def _escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


@dataclass(frozen=True)
class HtmlResult:
    """What :func:`static_html` wrote: the file, its size in bytes, the frames and the torque range."""

    path: Path
    size: int
    frames: int
    indices: np.ndarray
    tau_max: float | None


def static_html(
    path: str | Path,
    model,
    q: np.ndarray,
    t: np.ndarray,
    *,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    torque: np.ndarray | None = None,
    tau_max: float | None = None,
    rod_force: np.ndarray | None = None,
    force_scale: float = FORCE_SCALE,
    title: str | None = None,
    legend: bool = True,
    max_samples: int = limits.MAX_FRAMES,
) -> HtmlResult:
    """Write a self-contained HTML page (three.js inside, works offline) with the animation, paused at the
    first frame (play it from Open Controls ▸ Animations). Written atomically; the temporary meshcat server
    is stopped before this returns. Arguments as :func:`animate`."""
    fr = frames(
        model,
        q,
        t,
        fps=fps,
        speed=speed,
        torque=torque,
        tau_max=tau_max,
        rod_force=rod_force,
        force_scale=force_scale,
        max_samples=max_samples,
    )
    with Server() as server, _talking_to(server):
        vis = server.visualizer()
        decorate(vis)
        vis.set_animation(animation(vis, fr), play=False)
        html = vis.static_html()
    if legend:
        html = _insert_before_body_end(html, _legend(fr, title))
    write_text_atomic(path, html)
    return HtmlResult(Path(path), len(html.encode("utf-8")), len(fr), fr.indices, fr.tau_max)


def empty_html(path: str | Path) -> int:
    """The page :func:`static_html` makes, with nothing drawn (same camera and grid); returns its size."""
    with Server() as server, _talking_to(server):
        vis = server.visualizer()
        decorate(vis)
        html = vis.static_html()
    write_text_atomic(path, html)
    return len(html.encode("utf-8"))


def _insert_before_body_end(html: str, snippet: str) -> str:
    k = html.rfind("</body>")
    return html + snippet if k < 0 else html[:k] + snippet + html[k:]
