"""Video of both camera streams side by side with the detector's and estimator's overlays:
the true box (thin), the tracked detection's box, the horizon, and the estimate text."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["OverlayVideo", "draw_overlay"]


def draw_overlay(img_gray: np.ndarray, row: dict, cam, horizon=None) -> np.ndarray:
    """A BGR copy of one camera frame with its overlays drawn from a frame-log row."""
    import cv2

    out = cv2.cvtColor(img_gray, cv2.COLOR_GRAY2BGR)
    cx, cy = cam.cx, cam.cy

    def box(x, y, sx, sy, colour, thick, pad=4):
        if any(v is None or not math.isfinite(v) for v in (x, y, sx, sy)):
            return
        p0 = (int(round(x - sx / 2 + cx)) - pad, int(round(y - sy / 2 + cy)) - pad)
        p1 = (int(round(x + sx / 2 + cx)) + pad, int(round(y + sy / 2 + cy)) + pad)
        cv2.rectangle(out, p0, p1, colour, thick)

    if horizon is not None and getattr(horizon, "valid", True):
        try:
            xs = np.array([-cx, cam.width_px - cx])
            ys = np.asarray(horizon.y_at(xs), float)
            if np.all(np.isfinite(ys)):
                cv2.line(out, (0, int(ys[0] + cy)), (cam.width_px - 1, int(ys[1] + cy)), (0, 200, 0), 1)
        except (AttributeError, ZeroDivisionError, ValueError):
            pass
    if row.get("true_visible"):
        box(row.get("true_x_px"), row.get("true_y_px"), row.get("true_sx_px"), row.get("true_sy_px"), (200, 200, 0), 1, pad=8)
    if row.get("tracked"):
        box(row.get("meas_x_px"), row.get("meas_y_px"), row.get("meas_sx_px"), row.get("meas_sy_px"), (0, 0, 255), 2)
    lines = [f"{row['camera']}  t={row['t_s']:6.2f} s  range={row['range_m']:6.1f} m  true TTCPA={row['ttcpa_true_s']:5.2f} s"]
    t_est = row.get("ttcpa_est_s")
    if t_est is not None and math.isfinite(t_est):
        lines.append(f"est TTCPA={t_est:5.2f} s  CPA_h={row.get('cpa_h_est', float('nan')):5.1f} R  CPA_v={row.get('cpa_v_est', float('nan')):+5.1f} R")
    lines.append(f"decision: {row.get('decision_state')}  avoidance: {row.get('avoid_phase')}")
    for i, text in enumerate(lines):
        cv2.putText(out, text, (12, 30 + 28 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, text, (12, 30 + 28 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 1, cv2.LINE_AA)
    return out


class OverlayVideo:
    """Writes left | right camera frames with overlays to an mp4 (H.264 via imageio-ffmpeg)."""

    def __init__(self, path: Path, camera_names, rig, fps: float, scale: float = 0.5):
        import imageio.v2 as imageio

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.names = list(camera_names)
        self.rig = rig
        self.scale = scale
        self._writer = imageio.get_writer(str(self.path), fps=fps, codec="libx264", quality=7, macro_block_size=8)
        self.frames = 0

    def write(self, images: dict | None, rows: list[dict], own=None) -> None:
        import cv2

        from .camera import horizon_line

        if not images:
            return
        by_cam = {r["camera"]: r for r in rows}
        tiles = []
        for n in self.names:
            cam = self.rig.cameras[n]
            tile = draw_overlay(images[n], by_cam[n], cam, horizon_line(own, cam) if own is not None else None)
            if self.scale != 1.0:
                tile = cv2.resize(tile, None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_AREA)
            tiles.append(tile)
        frame = np.concatenate(tiles, axis=1)
        self._writer.append_data(frame[:, :, ::-1])
        self.frames += 1

    def close(self) -> None:
        self._writer.close()
