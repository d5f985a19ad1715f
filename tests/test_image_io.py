"""Tests of native/image_io.py (OpenImageIO files, colour-science luminance) and native/metrics.py."""
import os

import colour
import numpy as np
import pytest

from native.image_io import check_image, encode_png, luminance, read_image, write_image
from native.metrics import rel_mse, rmse


def test_exr_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(40)
    for c in (3, 4):
        img = (rng.standard_normal((13, 17, c)) * 10).astype(np.float32)
        img[0, 0, 0], img[1, 2, 1], img[2, 3, 2] = np.nan, np.inf, 1e30   # stored as they are
        img[5, 5] = -0.0
        p = tmp_path / f"x{c}.exr"
        write_image(p, img)
        back = read_image(p)
        assert back.shape == img.shape and back.dtype == np.float32
        assert np.array_equal(back, img, equal_nan=True)
    # row 0 is the top: a marker in the first row stays in the first row
    img = np.zeros((4, 3, 3), np.float32); img[0, 2] = 5
    write_image(tmp_path / "m.EXR", img)
    assert read_image(tmp_path / "m.EXR")[0, 2, 0] == 5


def test_png_is_srgb_encoded_8bit(tmp_path):
    rng = np.random.default_rng(41)
    img = rng.uniform(-0.2, 1.3, (9, 11, 4)).astype(np.float32)
    img[0, 0, :3] = [np.nan, np.inf, -np.inf]
    p = tmp_path / "x.png"
    write_image(p, img)
    back = read_image(p)
    assert back.shape == img.shape
    clipped = np.clip(np.nan_to_num(img.astype(np.float64), nan=0, posinf=1, neginf=0), 0, 1)
    expect = colour.cctf_encoding(clipped[..., :3], function="sRGB")
    assert np.abs(back[..., :3] - expect).max() <= 0.5 / 255 + 1e-6
    assert np.abs(back[..., 3] - clipped[..., 3]).max() <= 0.5 / 255 + 1e-6   # alpha stays linear
    assert np.array_equal(back[0, 0, :3], [0, 1, 0])
    # known values of the sRGB curve: linear 0.5 -> 0.7354 (code 188), 0.0031308 -> 0.0404
    assert np.array_equal(encode_png(np.array([[[0.5, 0.0031308, 1.0]]]))[0, 0], [188, 10, 255])
    # RGB (no alpha)
    write_image(tmp_path / "y.png", img[..., :3])
    assert read_image(tmp_path / "y.png").shape == (9, 11, 3)


def test_write_errors(tmp_path):
    img = np.zeros((2, 2, 3), np.float32)
    with pytest.raises(ValueError, match="unknown image extension"):
        write_image(tmp_path / "x.bmpx", img)
    with pytest.raises(ValueError, match="view"):
        write_image(tmp_path / "x.png", img, view="AgX")
    with pytest.raises(ValueError):
        write_image(tmp_path / "x.exr", np.zeros((2, 2), np.float32))
    with pytest.raises(FileNotFoundError):
        read_image(tmp_path / "missing.exr")


def test_luminance():
    row = colour.RGB_COLOURSPACES["ITU-R BT.709"].matrix_RGB_to_XYZ[1]
    assert luminance(np.ones(3)) == pytest.approx(1.0, abs=1e-7)
    assert luminance(np.ones(3, np.float32)).dtype == np.float32
    assert np.allclose(luminance(np.eye(3)), row, rtol=0, atol=1e-15)
    assert np.allclose(row, [0.2126, 0.7152, 0.0722], atol=1e-4)
    x = np.random.default_rng(42).random((4, 5, 6, 3))
    y = luminance(x)
    assert y.shape == (4, 5, 6) and np.allclose(y, (x * row).sum(-1))
    with np.errstate(all="raise"):
        bad = luminance(np.array([[np.nan, 0, 0], [np.inf, 0, 0], [np.inf, -np.inf, 0], [1, 1, 1]]))
    assert np.isnan(bad[0]) and bad[1] == np.inf and np.isnan(bad[2]) and np.isfinite(bad[3])
    with pytest.raises(ValueError):
        luminance(np.ones(4))


def test_the_kept_colour_constants_are_colour_sciences():
    """native/data/colour.json (tools/colour_constants.py) holds colour-science's numbers, bit for bit."""
    from native.kernels.colour import LUMINANCE_COEFFICIENTS
    row = np.asarray(colour.RGB_COLOURSPACES["ITU-R BT.709"].matrix_RGB_to_XYZ[1], np.float64)
    assert LUMINANCE_COEFFICIENTS.tobytes() == row.tobytes()


def test_metrics_match_numpy():
    rng = np.random.default_rng(43)
    a = rng.random((20, 30, 3)).astype(np.float32)
    b = rng.random((20, 30, 3)).astype(np.float32)
    d = a.astype(np.float64) - b
    assert rmse(a, b) == pytest.approx(np.sqrt(np.mean(d**2)), rel=1e-5)
    assert rel_mse(a, b) == pytest.approx(np.mean(d**2 / (b.astype(np.float64)**2 + 1e-2)), rel=1e-5)
    assert rel_mse(a, b, eps=0.5) == pytest.approx(np.mean(d**2 / (b.astype(np.float64)**2 + 0.5)), rel=1e-5)
    assert rmse(a, a) == 0 and rel_mse(a, a) == 0
    mask = rng.random((20, 30)) < 0.3
    assert rmse(a, b, mask) == pytest.approx(np.sqrt(np.mean(d[mask]**2)), rel=1e-6)
    assert rel_mse(a, b, mask) == pytest.approx(np.mean(d[mask]**2 / (b[mask].astype(np.float64)**2 + 1e-2)), rel=1e-6)
    # (H, W) images and a full mask agree with the unmasked path
    assert rmse(a[..., 0], b[..., 0]) == pytest.approx(rmse(a[..., 0], b[..., 0], np.ones((20, 30), bool)), rel=1e-5)
    a[3, 4, 1] = np.nan
    assert np.isnan(rmse(a, b)) and np.isnan(rel_mse(a, b))
    ok = np.ones((20, 30), bool); ok[3, 4] = False
    assert np.isfinite(rmse(a, b, ok))
    with pytest.raises(ValueError):
        rmse(a, b[:10])


def test_check_image_reads_every_pixel_and_refuses_truncated_files(tmp_path):
    rng = np.random.default_rng(42)
    img = rng.uniform(0, 1, (24, 20, 4)).astype(np.float32)   # noise: the files do not compress away
    import OpenImageIO as oiio
    for ext in (".exr", ".png", ".jpg"):
        p = tmp_path / f"x{ext}"
        if ext == ".jpg":   # the headless command writes JPEG too (through Blender)
            assert oiio.ImageBuf(np.ascontiguousarray(img[..., :3])).write(str(p))
        else:
            write_image(p, img)
        assert check_image(p) == (20, 24, 3 if ext == ".jpg" else 4)
        data = p.read_bytes()
        for keep in (len(data) - 1, len(data) * 2 // 3, 8, 0):   # a write cut short at any point
            cut = tmp_path / f"cut{keep}{ext}"
            cut.write_bytes(data[:keep])
            with pytest.raises(OSError, match="cannot read"):
                check_image(cut)


def test_core_renders_without_openimageio(tmp_path):
    """A Blender whose Python lacks OpenImageIO (the bpy 4.2 module) still renders: the core
    imports it only to read or write a file, and says so clearly when it is missing there."""
    import subprocess
    import sys
    code = """
import sys
sys.modules["OpenImageIO"] = None          # `import OpenImageIO` now raises ImportError
import numpy as np
sys.path.insert(0, "tests")
from native import Settings, render, image_io
from scenes import sphere_on_floor
img = render(sphere_on_floor(res=8), Settings(method="PT", samples=2, seed=1)).image
assert img.shape == (8, 8, 4) and np.isfinite(img).all() and img[..., :3].mean() > 0
try:
    image_io.write_image(sys.argv[1], img)
except ImportError as e:
    print("ImportError:", e)
"""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "x.exr")], cwd=root, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ImportError: reading and writing image files needs the OpenImageIO module" in proc.stdout
    assert not (tmp_path / "x.exr").exists()
