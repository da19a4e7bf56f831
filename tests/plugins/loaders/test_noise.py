"""Loaders say what is wrong in one line (issue 20): empty files, random bytes, long headers,
and libE57's C++ dumps, which must not reach stderr."""

from __future__ import annotations

import os
import types
from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.loaders import bag, e57, ply

from gluekit.api import InputError, RunContext


def _load(plugin: object, path: Path, ctx: RunContext | None = None) -> object:
    p = plugin.plugin  # type: ignore[attr-defined]
    return p.run(path, p.params(), ctx or RunContext())


@pytest.mark.parametrize("module", [ply, bag, e57])
def test_a_zero_byte_file_is_called_empty(tmp_path: Path, module: object) -> None:
    path = tmp_path / f"scan{module.plugin.suffixes[0]}"  # type: ignore[attr-defined]
    path.write_bytes(b"")
    with pytest.raises(InputError, match=r"the file is empty \(0 bytes\)$"):
        _load(module, path)


def test_random_bytes_bag_is_not_a_bag(tmp_path: Path) -> None:
    path = tmp_path / "noise.bag"
    path.write_bytes(np.random.default_rng(0).bytes(3000))
    with pytest.raises(InputError) as info:
        _load(bag, path)
    text = str(info.value)
    assert "not a ROS 1 bag" in text and "UnicodeDecodeError" not in text and "\n" not in text


def _ply_with_header_kb(path: Path, kb: int) -> Path:
    pts = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], dtype="<f4")
    comments = b""
    i = 0
    while len(comments) < kb * 1024:
        comments += b"comment scanner note %d: end_header is only a word here\n" % i
        i += 1
    head = (
        b"ply\nformat binary_little_endian 1.0\n"
        + comments
        + b"element vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    path.write_bytes(head + pts.tobytes())
    return path


def test_a_valid_ply_with_a_75_kb_header_loads(tmp_path: Path) -> None:
    path = _ply_with_header_kb(tmp_path / "long.ply", 75)
    assert path.stat().st_size > 75 * 1024
    cloud = _load(ply, path)
    assert np.allclose(cloud.points, [[0, 1, 2], [3, 4, 5]])  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("data", "phrase"),
    [
        (b"\x00\x13garbage" * 50, "does not start with 'ply'"),
        (
            b"ply\nformat ascii 1.0\nelement vertex 1\n" + b"comment x\n" * 10,
            "without 'end_header'",
        ),
        (b"ply\nformat ascii 1.0\nproperty\nend_header\n", "cannot parse 'property'"),
    ],
)
def test_broken_ply_headers_are_one_line(tmp_path: Path, data: bytes, phrase: str) -> None:
    path = tmp_path / "bad.ply"
    path.write_bytes(data)
    with pytest.raises(InputError) as info:
        _load(ply, path)
    assert phrase in str(info.value) and "\n" not in str(info.value)


def test_libe57_noise_is_captured_not_printed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    """A fake libE57 that dumps to fd 2 (as the C++ library does) and raises a dump."""
    path = tmp_path / "bad.e57"
    path.write_bytes(b"ASTM-E57" + bytes(2000))

    class Failing:
        def __init__(self, name: str) -> None:
            os.write(2, b"**** Got an e57 exception: checksum mismatch\n  Debug info:\n    x=1\n")
            raise RuntimeError(
                "\n**** Got an e57 exception: checksum mismatch (ErrorBadChecksum)\n"
                "  Debug info: \n    context: fileName=bad.e57 page=0\n"
            )

    monkeypatch.setitem(__import__("sys").modules, "pye57", types.SimpleNamespace(E57=Failing))
    with pytest.raises(InputError) as info:
        _load(e57, path)
    text = str(info.value)
    assert "\n" not in text and "Debug info" not in text
    assert (
        "not a readable E57 file: Got an e57 exception: checksum mismatch (ErrorBadChecksum)"
        in text
    )
    assert "(libE57: Got an e57 exception: checksum mismatch)" in text
    assert capfd.readouterr().err == ""


def test_a_real_damaged_e57_is_one_line(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pye57")
    path = tmp_path / "bad.e57"
    path.write_bytes(np.random.default_rng(1).bytes(2000))
    with pytest.raises(InputError) as info:
        _load(e57, path)
    assert "\n" not in str(info.value) and "Debug info" not in str(info.value)
    assert capfd.readouterr().err == ""
