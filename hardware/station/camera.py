"""Station cameras behind one small interface: a webcam through ffmpeg, or a virtual camera.

A :class:`Camera` is opened, read one JPEG at a time (``read`` waits for the next picture at the
camera's rate) and closed; a camera that fails raises :class:`CameraError` (the agent reports
"camera lost" and tries again; the run goes on). ``open_camera`` builds one from a source:

- ``"virtual"``: :class:`VirtualCamera`, a rendered view of the simulated motor (the wheel, a
  red pointer at the simulator's true angle, the time printed), drawn and JPEG-encoded with
  Pillow: the demo's stations and the tests exercise the whole path with real pictures;
- a device (``/dev/video0``) or ``lavfi:SPEC`` (ffmpeg's test sources): :class:`FfmpegCamera`,
  Debian's ``ffmpeg`` reading the webcam (V4L2) and writing MJPEG to a pipe.

Pictures are ``width``×``height`` (default 640×480) at ``fps`` (default 10) per second.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from PIL import Image, ImageDraw, ImageFont

DEFAULT_WIDTH, DEFAULT_HEIGHT, DEFAULT_FPS = 640, 480, 10.0
POINTER_RGB = (230, 0, 0)
"""The pointer's colour: nothing else in the virtual picture is this red."""
JPEG_QUALITY = 75
FFMPEG_READ_S = 5.0
"""A webcam that gives no picture for this long is lost."""
MAX_JPEG = 2 * 2**20


class CameraError(RuntimeError):
    """The camera cannot give a picture (unplugged, busy, no such device)."""


@dataclass(frozen=True)
class CameraSettings:
    """Where the pictures come from and their size [px] and rate [1/s].

    ``source`` is ``"virtual"``, a V4L2 device (``/dev/video0``) or ``lavfi:SPEC``."""

    source: str
    width: int = DEFAULT_WIDTH
    height: int = DEFAULT_HEIGHT
    fps: float = DEFAULT_FPS

    def __post_init__(self) -> None:
        if not 16 <= self.width <= 4096 or not 16 <= self.height <= 4096:
            raise ValueError(f"camera size {self.width}x{self.height}: each side 16..4096 px")
        if not 0.1 <= self.fps <= 60:
            raise ValueError(f"camera rate {self.fps}: 0.1..60 frames/s")
        if not self.source:
            raise ValueError("camera source: give 'virtual' or a device such as /dev/video0")


@dataclass(frozen=True)
class Picture:
    """One captured JPEG and the agent's monotonic clock [s] when it was taken."""

    jpeg: bytes
    captured_s: float
    width: int
    height: int


class Camera(Protocol):
    """What the agent's video link needs from a camera."""

    settings: CameraSettings
    on_demand: bool
    """True when a picture is made by ``read`` (drawn): reading less often costs less; False
    for a stream (a webcam), read at its own rate."""

    async def open(self) -> None:
        """Start capturing; raises ``CameraError`` when the camera cannot be opened."""
        ...

    async def read(self) -> Picture:
        """The next picture (waits for it at the camera's rate); raises ``CameraError``."""
        ...

    async def close(self) -> None:
        """Stop capturing (safe to call twice, or after a failure)."""
        ...


Scene = Callable[[], tuple[float, str]]
"""What the virtual camera films: the motor's angle [deg] and the caption (time) now."""


class VirtualCamera:
    """A rendered view of a simulated motor, paced at ``settings.fps`` on ``clock``.

    The pointer is drawn at the angle ``scene`` returns, clockwise from 12 o'clock (as the
    lab pages' wheel turns); the caption is printed at the top left. ``unplug()`` makes every
    read fail as a camera pulled out of its socket would, ``plug()`` undoes it.
    """

    def __init__(
        self,
        settings: CameraSettings,
        scene: Scene,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.settings = settings
        self.on_demand = True
        self.scene = scene
        self._clock = clock
        self._next = 0.0
        self._unplugged = False
        self._background: Image.Image | None = None
        size = max(10, settings.height // 20)
        self._font = ImageFont.load_default(size)

    def unplug(self) -> None:
        """Fail every read from now on (a test's unplugged camera)."""
        self._unplugged = True

    def plug(self) -> None:
        """Give pictures again."""
        self._unplugged = False

    async def open(self) -> None:
        if self._unplugged:
            raise CameraError("virtual camera unplugged")
        self._next = self._clock()

    async def read(self) -> Picture:
        delay = self._next - self._clock()
        if delay > 0:
            await asyncio.sleep(delay)
        period = 1.0 / self.settings.fps
        now = self._clock()
        self._next = max(self._next + period, now)  # late: take the next one at once, no burst
        if self._unplugged:
            raise CameraError("virtual camera unplugged")
        angle, caption = self.scene()
        jpeg = self.render(angle, caption)
        return Picture(jpeg, now, self.settings.width, self.settings.height)

    async def close(self) -> None:
        return

    @property
    def geometry(self) -> tuple[float, float, float]:
        """The wheel's centre and the pointer's length in pixels: (cx, cy, r)."""
        w, h = self.settings.width, self.settings.height
        return w / 2, h / 2 + h / 20, min(w, h) * 0.38

    def _wheel(self) -> Image.Image:
        if self._background is None:
            w, h = self.settings.width, self.settings.height
            image = Image.new("RGB", (w, h), (236, 239, 243))
            draw = ImageDraw.Draw(image)
            cx, cy, r = self.geometry
            draw.ellipse((cx - r * 1.12, cy - r * 1.12, cx + r * 1.12, cy + r * 1.12), (40, 44, 52))
            draw.ellipse((cx - r, cy - r, cx + r, cy + r), (150, 160, 175))
            for i in range(12):  # a dial: where the pointer stands can be read off
                a = math.radians(i * 30)
                inner = r * (0.8 if i % 3 else 0.7)
                x0, y0 = cx + inner * math.sin(a), cy - inner * math.cos(a)
                x1, y1 = cx + r * 0.95 * math.sin(a), cy - r * 0.95 * math.cos(a)
                draw.line((x0, y0, x1, y1), (250, 250, 250), max(2, w // 300))
            self._background = image
        return self._background

    def render(self, angle_deg: float, caption: str) -> bytes:
        """One picture of the wheel with the pointer at ``angle_deg``, as a JPEG."""
        image = self._wheel().copy()
        draw = ImageDraw.Draw(image)
        cx, cy, r = self.geometry
        a = math.radians(angle_deg)
        tip = (cx + r * 0.92 * math.sin(a), cy - r * 0.92 * math.cos(a))
        width = max(6, self.settings.width // 60)
        draw.line((cx, cy, *tip), POINTER_RGB, width)
        hub = width * 1.2
        draw.ellipse((cx - hub, cy - hub, cx + hub, cy + hub), (30, 30, 30))
        draw.text(
            (self.settings.width // 40, self.settings.height // 40),
            caption,
            (0, 0, 0),
            font=self._font,
        )
        out = io.BytesIO()
        image.save(out, "JPEG", quality=JPEG_QUALITY)
        return out.getvalue()


def pointer_angle(jpeg: bytes, geometry: tuple[float, float, float]) -> float | None:
    """The pointer's angle [deg, 0..360) in a virtual camera's picture, read off its red pixels
    (None when there are none): how the tests check what a viewer was shown."""
    with Image.open(io.BytesIO(jpeg)) as opened:
        image = opened.convert("RGB")
    cx, cy, r = geometry
    sx = sy = 0.0
    n = 0
    pixels = image.load()
    assert pixels is not None
    step = 1
    lo_x, hi_x = int(max(0, cx - r)), int(min(image.width, cx + r))
    lo_y, hi_y = int(max(0, cy - r)), int(min(image.height, cy + r))
    for y in range(lo_y, hi_y, step):
        for x in range(lo_x, hi_x, step):
            red, green, blue = pixels[x, y]  # type: ignore[misc]
            if red > 170 and green < 90 and blue < 90 and math.hypot(x - cx, y - cy) > r * 0.3:
                sx += x - cx
                sy += y - cy
                n += 1
    if n == 0:
        return None
    return math.degrees(math.atan2(sx, -sy)) % 360.0


class FfmpegCamera:
    """A webcam (or an ffmpeg test source) read through Debian's ``ffmpeg`` as MJPEG.

    ffmpeg scales to the configured size, paces to the configured rate and writes one JPEG after
    another to its stdout; a picture is split off at each JPEG end marker.
    """

    def __init__(self, settings: CameraSettings, *, ffmpeg: str = "ffmpeg") -> None:
        self.settings = settings
        self.on_demand = False
        self.ffmpeg = ffmpeg
        self._proc: asyncio.subprocess.Process | None = None
        self._buffer = b""

    def command(self) -> list[str]:
        """The ffmpeg command line for the source."""
        s = self.settings
        if s.source.startswith("lavfi:"):
            source = ["-f", "lavfi", "-i", s.source.removeprefix("lavfi:")]
        else:
            source = ["-f", "v4l2", "-framerate", f"{s.fps:g}", "-i", s.source]
        return [
            self.ffmpeg, "-hide_banner", "-loglevel", "error", "-nostdin", *source,
            "-vf", f"scale={s.width}:{s.height}", "-r", f"{s.fps:g}",
            "-c:v", "mjpeg", "-q:v", "5", "-f", "mjpeg", "pipe:1",
        ]  # fmt: skip

    async def open(self) -> None:
        if shutil.which(self.ffmpeg) is None:
            raise CameraError(f"{self.ffmpeg} is not installed (apt-get install ffmpeg)")
        self._buffer = b""
        try:
            self._proc = await asyncio.create_subprocess_exec(
                *self.command(),
                stdin=asyncio.subprocess.DEVNULL,
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
            )
        except OSError as err:
            raise CameraError(f"cannot start ffmpeg: {err}") from err

    async def read(self) -> Picture:
        proc = self._proc
        if proc is None or proc.stdout is None:
            raise CameraError("camera not open")
        while (end := self._buffer.find(b"\xff\xd9")) < 0:
            if len(self._buffer) > MAX_JPEG:
                raise CameraError("ffmpeg wrote something that is not MJPEG")
            try:
                chunk = await asyncio.wait_for(proc.stdout.read(65536), FFMPEG_READ_S)
            except TimeoutError as err:
                raise CameraError(f"no picture from {self.settings.source} for 5 s") from err
            if not chunk:
                raise CameraError(await self._why())
            self._buffer += chunk
        start = self._buffer.find(b"\xff\xd8")
        jpeg, self._buffer = self._buffer[max(start, 0) : end + 2], self._buffer[end + 2 :]
        return Picture(jpeg, time.monotonic(), self.settings.width, self.settings.height)

    async def _why(self) -> str:
        proc = self._proc
        detail = ""
        if proc is not None and proc.stderr is not None:
            with contextlib.suppress(TimeoutError):
                detail = (await asyncio.wait_for(proc.stderr.read(2000), 1.0)).decode(
                    "utf-8", "replace"
                )
        last = detail.strip().splitlines()[-1] if detail.strip() else "ffmpeg stopped"
        return f"camera {self.settings.source} lost: {last}"

    async def close(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None or proc.returncode is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(proc.wait(), 5)


def open_camera(settings: CameraSettings, scene: Scene | None = None) -> Camera:
    """The camera for ``settings``: virtual (filming ``scene``, which it needs) or ffmpeg."""
    if settings.source == "virtual":
        if scene is None:
            raise ValueError("a virtual camera films a simulated motor: this station has none")
        return VirtualCamera(settings, scene)
    return FfmpegCamera(settings)
