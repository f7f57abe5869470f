"""TEX.004's image checks: a texture that resolves can still be cut short or damaged, which
TEX.001 passed and renderers draw black or not at all."""

import struct
import zlib

import pytest

from bestiary.validators.shading import image_fault


def png_bytes(width: int = 8, height: int = 8) -> bytes:
    raw = b"".join(b"\x00" + bytes(range(3 * width)) for _ in range(height))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + \
            struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2,
                                                               0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def test_a_whole_png_passes(tmp_path):
    (tmp_path / "a.png").write_bytes(png_bytes())
    assert image_fault(str(tmp_path / "a.png")) is None


@pytest.mark.parametrize("damage, says", [
    (lambda b: b[:len(b) - 12], "no IEND chunk"),
    (lambda b: b[:60], "is cut short"),
    (lambda b: b[:40] + bytes([b[40] ^ 0xFF]) + b[41:], "fails its CRC"),
    (lambda b: b"GIF89a" + b[6:], "is not a PNG file"),
    (lambda b: b[:8] + b[33:], "does not start with an IHDR chunk"),
])
def test_a_damaged_png_is_named(tmp_path, damage, says):
    (tmp_path / "a.png").write_bytes(damage(png_bytes()))
    fault = image_fault(str(tmp_path / "a.png"))
    assert fault is not None and says in fault


def test_a_jpeg_cut_short_is_named(tmp_path):
    oiio = pytest.importorskip("OpenImageIO")
    path = tmp_path / "a.jpg"
    image = oiio.ImageBuf(oiio.ImageSpec(16, 16, 3, oiio.UINT8))
    assert image.write(str(path))
    assert image_fault(str(path)) is None
    whole = path.read_bytes()
    path.write_bytes(whole + b"appended by a camera")          # bytes after the end: whole
    assert image_fault(str(path)) is None
    path.write_bytes(whole[:-40])
    assert "no end-of-image marker" in image_fault(str(path))


def test_other_formats_are_read_whole_through_openimageio(tmp_path):
    oiio = pytest.importorskip("OpenImageIO")
    path = tmp_path / "a.exr"
    assert oiio.ImageBuf(oiio.ImageSpec(32, 32, 3, oiio.FLOAT)).write(str(path))
    assert image_fault(str(path)) is None
    path.write_bytes(path.read_bytes()[:200])
    assert image_fault(str(path)).startswith("cannot be read")
