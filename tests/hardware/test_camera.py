"""The station cameras and the video frame format (``hardware.station.camera*``)."""

from __future__ import annotations

import asyncio
import io
import math
import shutil

import pytest
from PIL import Image

from hardware.station.camera import (
    CameraError,
    CameraSettings,
    FfmpegCamera,
    VirtualCamera,
    open_camera,
    pointer_angle,
)
from hardware.station.camera_frames import (
    VideoFrameError,
    decode_video_frame,
    encode_video_frame,
    lost_frame,
    with_station,
)
from hardware.station.frames import FrameError, peek_header

needs_ffmpeg = pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="apt-get install ffmpeg")


def _jpeg_size(jpeg: bytes) -> tuple[int, int]:
    with Image.open(io.BytesIO(jpeg)) as image:
        assert image.format == "JPEG"
        return image.size


def test_a_frame_round_trips_and_is_never_taken_for_samples() -> None:
    """What the agent packs the server reads back, stamped with the station; the sample
    frames' decoder refuses it (both kinds may meet one socket's reader)."""
    jpeg = VirtualCamera(CameraSettings("virtual"), lambda: (0.0, "")).render(10, "t")
    raw = encode_video_frame(
        picture=jpeg, width=640, height=480, seq=7, captured_s=12.5, run_id=3, run_t_s=1.25
    )
    frame = decode_video_frame(with_station(raw, 42))
    assert (frame.station_id, frame.run_id, frame.seq) == (42, 3, 7)
    assert (frame.captured_s, frame.run_t_s, frame.width, frame.height) == (12.5, 1.25, 640, 480)
    assert frame.picture == jpeg and not frame.lost
    idle = decode_video_frame(encode_video_frame(picture=jpeg, width=1, height=1, seq=0,
                                                 captured_s=0.0))  # fmt: skip
    assert idle.run_id == 0 and math.isnan(idle.run_t_s)
    lost = decode_video_frame(lost_frame("unplugged", seq=1, captured_s=1.0))
    assert lost.lost and lost.reason == "unplugged"
    with pytest.raises(FrameError):
        peek_header(raw)


@pytest.mark.parametrize(
    ("payload", "why"),
    [
        (b"NXV1", "not a video frame"),
        (b"\x01" * 60, "not a video frame"),
        (encode_video_frame(picture=b"GIF89a", width=1, height=1, seq=0, captured_s=0.0),
         "not a JPEG"),
        (encode_video_frame(picture=b"\xff\xd8", width=1, height=1, seq=0, captured_s=math.inf),
         "captured_s"),
    ],
)  # fmt: skip
def test_a_bad_frame_is_refused_with_the_reason(payload: bytes, why: str) -> None:
    with pytest.raises(VideoFrameError, match=why):
        decode_video_frame(payload)


@pytest.mark.parametrize("angle", [0.0, 33.0, 90.0, 179.0, 271.5, 359.0, 725.0])
def test_the_virtual_picture_shows_the_angle(angle: float) -> None:
    """The pointer in the JPEG stands at the angle it was drawn at (mod 360, within 1.5° at
    320×240: the pixels' quantization and the JPEG's blur)."""
    camera = VirtualCamera(CameraSettings("virtual", width=320, height=240), lambda: (0.0, ""))
    shown = pointer_angle(camera.render(angle, "S01  run 1  t = 0.50 s"), camera.geometry)
    assert shown is not None
    assert abs((shown - angle + 180) % 360 - 180) < 1.5


def test_an_unplugged_virtual_camera_fails_and_comes_back() -> None:
    async def scenario() -> tuple[tuple[int, int], str]:
        camera = VirtualCamera(CameraSettings("virtual", width=160, height=120, fps=50),
                               lambda: (45.0, "x"))  # fmt: skip
        await camera.open()
        first = await camera.read()
        camera.unplug()
        with pytest.raises(CameraError) as lost:
            await camera.read()
        camera.plug()
        await camera.open()
        await camera.read()
        return _jpeg_size(first.jpeg), str(lost.value)

    size, why = asyncio.run(scenario())
    assert size == (160, 120)
    assert why == "virtual camera unplugged"


def test_settings_refuse_nonsense_with_the_field() -> None:
    with pytest.raises(ValueError, match="size 10x480"):
        CameraSettings("virtual", width=10)
    with pytest.raises(ValueError, match="rate 0"):
        CameraSettings("virtual", fps=0)
    with pytest.raises(ValueError, match="simulated motor"):
        open_camera(CameraSettings("virtual"))


@needs_ffmpeg
def test_ffmpeg_gives_jpegs_of_the_configured_size_then_reports_a_lost_camera() -> None:
    """ffmpeg's test source through the same reader as a webcam: JPEGs at the size asked;
    ffmpeg dying (a camera pulled out) is a ``CameraError`` with ffmpeg's reason."""

    async def scenario() -> tuple[list[tuple[int, int]], str]:
        camera = FfmpegCamera(CameraSettings("lavfi:testsrc=size=640x480:rate=25", 320, 240, 10))
        await camera.open()
        sizes = [_jpeg_size((await camera.read()).jpeg) for _ in range(3)]
        assert camera._proc is not None
        camera._proc.kill()
        why = ""
        for _ in range(100):  # what ffmpeg wrote before it died is still read first
            try:
                await camera.read()
            except CameraError as err:
                why = str(err)
                break
        await camera.close()
        return sizes, why

    sizes, why = asyncio.run(scenario())
    assert sizes == [(320, 240)] * 3
    assert why.startswith("camera lavfi:testsrc=size=640x480:rate=25 lost")


@needs_ffmpeg
def test_a_missing_webcam_is_a_camera_error() -> None:
    async def scenario() -> str:
        camera = FfmpegCamera(CameraSettings("/dev/video-none"))
        await camera.open()
        try:
            with pytest.raises(CameraError) as lost:
                await camera.read()
        finally:
            await camera.close()
        return str(lost.value)

    why = asyncio.run(scenario())
    assert why.startswith("camera /dev/video-none lost:")
    assert "video-none" in why.removeprefix("camera /dev/video-none lost:")
