"""The picture ``lerobot-eval`` writes into its videos: the fixed camera at a size a person can watch,
with each fingertip's measured and commanded force and its centre of pressure drawn over it.

Per finger (thumb, index, middle), one panel in the top-left corner:

- a bar of the measured normal force F_t, N, against the commanded F_d (a tick on the bar), scaled to
  ``FORCE_FULL_SCALE_N``;
- a disc of the sensor's contact area with the measured CoP (filled dot) and the commanded C_d (ring),
  scaled to ``COP_FULL_SCALE_MM``.

The last line says the step, the plunger travel and, once decided, the outcome.
"""

from __future__ import annotations

import numpy as np

FORCE_FULL_SCALE_N = 8.0  # longest bar; above the robot's 6 N clip on F_d
COP_FULL_SCALE_MM = 10.0  # disc radius; above the robot's 9 mm clip on C_d
MEASURED = (60, 220, 60)  # RGB
COMMANDED = (255, 170, 40)
TEXT = (255, 255, 255)
PANEL = (0, 0, 0)


def draw_overlay(frame: np.ndarray, fingers: list[str], force_n, commanded_force_n, cop_mm, commanded_cop_mm,
                 footer: str) -> np.ndarray:
    """A copy of ``frame`` (HxWx3 uint8 RGB) with the tactile panels and ``footer`` drawn on it. NaN
    values (no reading, no command yet) are left out of the drawing and printed as "--"."""
    import cv2

    img = np.ascontiguousarray(frame).copy()
    h, w = img.shape[:2]
    scale = max(0.35, h / 960.0)
    row_h = int(round(56 * scale * 2))
    font = cv2.FONT_HERSHEY_SIMPLEX
    thick = max(1, int(round(scale * 2)))
    # Text column as wide as the longest label can be; the CoP disc sits to its right.
    text_w = cv2.getTextSize("middle F 10.00 N  F_d 10.00 N", font, 0.5 * scale * 2, thick)[0][0]
    panel_w = min(w, text_w + row_h + 12)
    overlay = img.copy()
    cv2.rectangle(overlay, (0, 0), (panel_w, row_h * len(fingers) + 6), PANEL, -1)
    img = cv2.addWeighted(overlay, 0.55, img, 0.45, 0)
    for i, f in enumerate(fingers):
        y0 = 4 + i * row_h
        f_t, f_d = float(force_n[i]), float(commanded_force_n[i])
        label = f"{f:<6} F {_fmt(f_t)} N  F_d {_fmt(f_d)} N"
        cv2.putText(img, label, (6, y0 + int(22 * scale * 2)), font, 0.5 * scale * 2, TEXT, thick, cv2.LINE_AA)
        bar_x0, bar_y = 6, y0 + int(36 * scale * 2)
        bar_w = text_w
        cv2.rectangle(img, (bar_x0, bar_y), (bar_x0 + bar_w, bar_y + int(8 * scale * 2)), (90, 90, 90), -1)
        if np.isfinite(f_t):
            fill = int(bar_w * np.clip(f_t / FORCE_FULL_SCALE_N, 0.0, 1.0))
            cv2.rectangle(img, (bar_x0, bar_y), (bar_x0 + fill, bar_y + int(8 * scale * 2)), MEASURED, -1)
        if np.isfinite(f_d):
            x = bar_x0 + int(bar_w * np.clip(f_d / FORCE_FULL_SCALE_N, 0.0, 1.0))
            cv2.line(img, (x, bar_y - 3), (x, bar_y + int(8 * scale * 2) + 3), COMMANDED, thick + 1)
        # CoP disc, sensor frame (x right, y up), mm.
        r = row_h // 2 - 4
        cx, cy = panel_w - r - 6, y0 + row_h // 2
        cv2.circle(img, (cx, cy), r, (150, 150, 150), 1, cv2.LINE_AA)
        for cop, color, filled in ((commanded_cop_mm[i], COMMANDED, False), (cop_mm[i], MEASURED, True)):
            cop = np.asarray(cop, dtype=np.float64)
            if np.all(np.isfinite(cop)):
                px = cx + int(r * np.clip(cop[0] / COP_FULL_SCALE_MM, -1, 1))
                py = cy - int(r * np.clip(cop[1] / COP_FULL_SCALE_MM, -1, 1))
                cv2.circle(img, (px, py), max(3, r // 6), color, -1 if filled else thick, cv2.LINE_AA)
    cv2.putText(img, footer, (6, h - 10), font, 0.5 * scale * 2, TEXT, thick, cv2.LINE_AA)
    return img


def _fmt(v: float) -> str:
    return "--" if not np.isfinite(v) else f"{v:4.2f}"
