"""Closed form of the bouncing ball of ``tools/testfmus/c/ball.c`` (independent of any FMU or solver).

Between events the motion is a parabola, h(t) = h + v s - g s^2 / 2, v(t) = v - g s; the next
impact is the positive root s = (v + sqrt(v^2 + 2 g h)) / g; at an impact v := -e v; at t_kick
(once) v := v + dv_kick.
"""
from __future__ import annotations

import math


def ball(t_end: float, *, g=9.81, e=0.7, h0=1.0, v0=0.0, t_kick=1.2, dv_kick=3.0):
    """Return ``(bounce_times, state_at)``: impact times up to ``t_end`` and a function t -> (h, v)."""
    segments = []  # (t_start, h, v) valid from t_start
    t, h, v = 0.0, h0, v0
    bounces = []
    kicked = False
    while t < t_end:
        s_hit = (v + math.sqrt(v * v + 2 * g * h)) / g if (h > 0 or v > 0) else math.inf
        t_hit = t + s_hit
        segments.append((t, h, v))
        t_next = min(t_hit, t_kick if not kicked else math.inf, t_end)
        s = t_next - t
        h, v = h + v * s - 0.5 * g * s * s, v - g * s
        t = t_next
        if t == t_hit and t < t_end:
            h, v = 0.0, -e * v
            bounces.append(t)
        if not kicked and t == t_kick:
            v += dv_kick
            kicked = True

    def state_at(tq: float):
        seg = max((sg for sg in segments if sg[0] <= tq), key=lambda sg: sg[0])
        s = tq - seg[0]
        return seg[1] + seg[2] * s - 0.5 * g * s * s, seg[2] - g * s

    return bounces, state_at
