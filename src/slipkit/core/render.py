"""Pictures of a MuJoCo world: off-screen scene frames, taxel images beside them, MP4 files.

:class:`SceneRenderer` renders a model's scene off-screen with ``mujoco.Renderer`` from a
free camera (``MUJOCO_GL=egl`` on machines without a display). :func:`heat_panel` draws
tactile images (any number of 2-D arrays, one per pad or finger) as a colour-mapped panel,
:func:`side_by_side` puts it beside the scene, and :func:`write_mp4` encodes frames with
imageio's ffmpeg (shipped with the ``imageio-ffmpeg`` wheel). :func:`require_display`
refuses, with a clear message, what needs a screen when there is none.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from slipkit.core.config import ConfigError

__all__ = [
    "SceneRenderer",
    "heat_panel",
    "side_by_side",
    "write_mp4",
    "require_display",
    "media_or_warning",
    "check_rerun_file",
]


def require_display() -> None:
    """Raise :class:`ConfigError` unless a display is available (``DISPLAY`` or Wayland)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError(
            "MuJoCo's viewer needs a display and none is set (DISPLAY / WAYLAND_DISPLAY); "
            "render off-screen instead (render_mode='rgb_array', trial videos)"
        )


def check_rerun_file(path: str) -> None:
    """``--rerun FILE.rrd`` ('' = none): a .rrd file in an existing folder, and the optional
    rerun-sdk installed; refused with :class:`ConfigError` otherwise."""
    if not path:
        return
    if Path(path).suffix != ".rrd" or not Path(path).resolve().parent.is_dir():
        raise ConfigError(f"--rerun {path!r}: give a .rrd file in an existing folder")
    try:
        import rerun  # noqa: F401
    except ImportError:
        raise ConfigError("--rerun needs rerun-sdk: pip install 'slipkit[rerun]'") from None


class SceneRenderer:
    """Off-screen frames of ``model``'s scene from a free camera."""

    def __init__(
        self,
        model,
        width: int = 320,
        height: int = 240,
        *,
        lookat: Sequence[float] = (0.0, 0.0, 0.0),
        distance: float = 1.0,
        azimuth: float = 90.0,
        elevation: float = -10.0,
    ) -> None:
        import mujoco

        self._renderer = mujoco.Renderer(model, int(height), int(width))
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = np.asarray(lookat, float)
        cam.distance, cam.azimuth, cam.elevation = float(distance), float(azimuth), float(elevation)
        self.camera = cam

    def frame(self, data) -> np.ndarray:
        """The scene of ``data`` now, (height, width, 3) uint8."""
        self._renderer.update_scene(data, self.camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        self._renderer.close()


def _colormap(values: np.ndarray) -> np.ndarray:
    """[0, 1] -> RGB uint8 (matplotlib's viridis)."""
    from matplotlib import colormaps

    rgba = colormaps["viridis"](np.clip(values, 0.0, 1.0))
    return (rgba[..., :3] * 255).astype(np.uint8)


def heat_panel(images: Sequence[np.ndarray], vmax: float, height: int, gap: int = 6) -> np.ndarray:
    """Tactile images (2-D arrays, e.g. one 7 x 4 pad each) side by side, scaled to ``height``
    pixels, colour-mapped over [0, ``vmax``]; (height, width, 3) uint8."""
    tiles = []
    for img in images:
        img = np.asarray(img, float)
        cell = max(1, height // img.shape[0])
        big = np.kron(img / max(vmax, 1e-9), np.ones((cell, cell)))
        tile = np.zeros((height, big.shape[1], 3), np.uint8)
        tile[: big.shape[0]] = _colormap(big)
        tiles += [tile, np.zeros((height, gap, 3), np.uint8)]
    return np.concatenate(tiles[:-1], axis=1)


def side_by_side(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Two images next to each other (the shorter padded with black at the bottom); the width
    is made even (video encoders need even sizes)."""
    h = max(left.shape[0], right.shape[0])
    pad = lambda im: np.pad(im, ((0, h - im.shape[0]), (0, 0), (0, 0)))  # noqa: E731
    out = np.concatenate([pad(left), pad(right)], axis=1)
    if out.shape[1] % 2:
        out = np.pad(out, ((0, 0), (0, 1), (0, 0)))
    if out.shape[0] % 2:
        out = np.pad(out, ((0, 1), (0, 0), (0, 0)))
    return out


def write_mp4(path: str | Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Encode ``frames`` (H x W x 3 uint8) as an H.264 MP4 (through a temporary file)."""
    import imageio_ffmpeg

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not frames:
        raise ConfigError(f"{path.name}: no frames to write")
    tmp = path.with_name(path.stem + ".tmp.mp4")
    h, w = frames[0].shape[:2]
    writer = imageio_ffmpeg.write_frames(
        str(tmp), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=6,
        macro_block_size=2, ffmpeg_log_level="error",
    )  # fmt: skip
    writer.send(None)
    for frame in frames:
        writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
    writer.close()
    os.replace(tmp, path)
    return path


def media_or_warning(write, what: str) -> None:
    """Run ``write()`` (videos, a Rerun file); if this machine cannot render (no OpenGL
    platform: set ``MUJOCO_GL=egl`` or ``osmesa``), say so in one line instead of failing a
    run whose results are already written."""
    try:
        write()
    except (mujoco.FatalError, RuntimeError, OSError, ImportError) as err:
        print(f"{what}: skipped, this machine cannot render ({str(err).splitlines()[0][:200]})")
