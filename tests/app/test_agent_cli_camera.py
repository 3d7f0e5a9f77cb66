"""``nxtlab agent``'s camera options and the stations file's ``"camera"`` entries."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from app.cli import _nxt_station, _stations_from, build_parser
from hardware.station.camera import CameraSettings


def _args(*extra: str) -> argparse.Namespace:
    return build_parser().parse_args(["agent", *extra])


def test_the_flags_give_the_station_its_camera() -> None:
    args = _args("--token", "t", "--camera", "/dev/video2", "--camera-size", "320x240",
                 "--camera-fps", "5")  # fmt: skip
    [(station, _port)] = _stations_from(args)
    assert station.camera == CameraSettings("/dev/video2", 320, 240, 5.0)
    [(plain, _)] = _stations_from(_args("--token", "t"))
    assert plain.camera is None  # no camera unless asked for


def test_each_stations_file_entry_may_have_its_own_camera(tmp_path: Path) -> None:
    path = tmp_path / "st.json"
    path.write_text(json.dumps([
        {"name": "S01", "token": "a", "camera": "virtual"},
        {"name": "S02", "token": "b", "camera": {"source": "/dev/video1", "width": 320,
                                                 "height": 240, "fps": 2}},
        {"name": "S03", "token": "c"},
    ]))  # fmt: skip
    found = _stations_from(_args("--stations-file", str(path), "--camera-fps", "8"))
    assert [s.camera for s, _ in found] == [
        CameraSettings("virtual", 640, 480, 8.0),
        CameraSettings("/dev/video1", 320, 240, 2.0),
        None,
    ]


def test_bad_camera_settings_are_refused_naming_the_station_and_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "st.json"
    path.write_text(json.dumps([{"name": "S01", "token": "a", "camera": {"source": "virtual",
                                                                         "fps": 0}}]))  # fmt: skip
    with pytest.raises(SystemExit, match=r"station 'S01': camera: camera rate 0.0: 0.1..60"):
        _stations_from(_args("--stations-file", str(path)))
    with pytest.raises(SystemExit):
        _args("--token", "t", "--camera-size", "640")
    assert "give WIDTHxHEIGHT such as 640x480, not '640'" in capsys.readouterr().err
    [(station, _)] = _stations_from(_args("--token", "t", "--camera", "virtual"))
    with pytest.raises(SystemExit, match="the virtual camera films a simulated motor"):
        _nxt_station(station, "tcp://127.0.0.1:7001", "brick")
