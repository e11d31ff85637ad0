"""Writing rendered frames: an H.264 MP4 (imageio-ffmpeg's bundled ffmpeg) and/or numbered PNGs.

The MP4 is written to ``NAME.part.mp4`` beside the target and renamed when the sink closes, so an
existing file is never replaced before a new one is complete, and a run interrupted with Ctrl-C
(which closes the sink through its context manager) still leaves a playable video of the frames so
far. Pixel format yuv420p (plays everywhere) needs even sizes; frames here are multiples of 16, so
ffmpeg never rescales. PNG frames are ``frame_00000.png``, … in ``png_dir`` (fast zlib level 1).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from tmill.errors import OutputError
from tmill.io.runfile import check_writable

#: x264 rate factor and preset. These flat-coloured pictures show no visible artefacts at CRF 20;
#: "superfast" encodes an 800×800 frame in ~11 ms on one core here (veryfast: ~23 ms, which made
#: encoding, not drawing, the bottleneck on a 2-core machine) for ~30 % larger files.
CRF = 20
PRESET = "superfast"


def check_output(path: Path, overwrite: bool) -> None:
    """Refuse to replace ``path`` unless ``overwrite``; its directory must exist, writable."""
    if path.exists() and path.is_dir():
        raise OutputError(f"{path}: is a directory; give a file name")
    check_writable(path, overwrite)


def write_png(path: Path, image: np.ndarray, overwrite: bool = False, small: bool = True) -> None:
    """Write one (S, S, 3) uint8 image as PNG; ``small`` optimises for size (snapshots)."""
    from PIL import Image

    path = Path(path)
    check_output(path, overwrite)
    try:
        if small:
            Image.fromarray(image).save(path, optimize=True)
        else:
            Image.fromarray(image).save(path, compress_level=1)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc})") from None


class FrameSink:
    """Collects rendered frames into an MP4 (``mp4``) and/or a directory of PNGs (``png_dir``).

    ``fps``: frames per second of the video; ``overwrite``: allow replacing an existing MP4 or PNG
    frames. All frames must have the shape of the first, (S, S, 3) uint8 with S a multiple of 16.
    Use as a context manager or call :meth:`close`.
    """

    def __init__(
        self, mp4: Path | None, png_dir: Path | None, fps: float = 30, overwrite: bool = False
    ) -> None:
        if mp4 is None and png_dir is None:
            raise OutputError("nothing to write: give an MP4 file, a PNG directory, or both")
        if not fps > 0:
            raise OutputError(f"--fps {fps}: must be positive")
        self.mp4 = Path(mp4) if mp4 is not None else None
        self.png_dir = Path(png_dir) if png_dir is not None else None
        self.fps = float(fps)
        self.overwrite = overwrite
        self.count = 0
        self._shape: tuple[int, ...] | None = None
        self._writer: Any = None
        self._part: Path | None = None
        if self.mp4 is not None:
            if self.mp4.suffix.lower() != ".mp4":
                raise OutputError(f"{self.mp4}: the video must be an .mp4 file")
            check_output(self.mp4, overwrite)
            self._part = self.mp4.with_name(self.mp4.stem + ".part.mp4")
        if self.png_dir is not None:
            if self.png_dir.exists() and not self.png_dir.is_dir():
                raise OutputError(f"{self.png_dir}: exists and is not a directory")
            if self.png_dir.is_dir() and any(self.png_dir.glob("frame_*.png")) and not overwrite:
                raise OutputError(
                    f"{self.png_dir}: already holds frame_*.png files; pass --overwrite or "
                    "choose another --png directory"
                )
            try:
                self.png_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise OutputError(f"{self.png_dir}: cannot create ({exc.strerror})") from None

    def _open_video(self, shape: tuple[int, ...]) -> None:
        import imageio.v2 as imageio

        assert self._part is not None
        try:
            self._writer = imageio.get_writer(
                self._part,
                format="FFMPEG",  # type: ignore[arg-type]
                mode="I",
                fps=self.fps,
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=16,
                ffmpeg_log_level="error",
                ffmpeg_params=["-crf", str(CRF), "-preset", PRESET],
            )
        except OSError as exc:
            raise OutputError(f"{self.mp4}: cannot start ffmpeg ({exc})") from None

    def add(self, image: np.ndarray) -> None:
        """Append one frame, (S, S, 3) uint8."""
        image = np.asarray(image)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"frames must be (S, S, 3) uint8, got {image.shape} {image.dtype}")
        if self._shape is None:
            if image.shape[0] % 16 or image.shape[1] % 16:
                raise ValueError(f"frame size {image.shape[:2]} is not a multiple of 16")
            self._shape = image.shape
            if self.mp4 is not None:
                self._open_video(image.shape)
        elif image.shape != self._shape:
            raise ValueError(f"frame {self.count} has shape {image.shape}, expected {self._shape}")
        if self._writer is not None:
            try:
                self._writer.append_data(image)
            except (OSError, BrokenPipeError) as exc:
                raise OutputError(
                    f"{self.mp4}: ffmpeg failed at frame {self.count} ({exc})"
                ) from None
        if self.png_dir is not None:
            name = self.png_dir / f"frame_{self.count:05d}.png"
            write_png(name, image, overwrite=True, small=False)
        self.count += 1

    def close(self) -> None:
        """Finish the video (ffmpeg writes the index) and move it into place."""
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.close()
            except (OSError, RuntimeError) as exc:
                raise OutputError(f"{self.mp4}: ffmpeg failed while finishing ({exc})") from None
            assert self._part is not None and self.mp4 is not None
            os.replace(self._part, self.mp4)

    def __enter__(self) -> FrameSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
