"""The Python module against the Rust library (through btvol's command line, the same
code), on numpy arrays of every supported dtype and order, VTK image data, bad input,
threads and cancellation. Run by scripts/test-python.sh (BTVOL_CLI: the btvol binary)."""

import os
import struct
import subprocess
import sys
import threading
import time
import zlib

import numpy as np
import pytest

import btvol

CLI = os.environ.get("BTVOL_CLI")


def sphere(n=20, dtype=np.float32):
    """|p - c| on an (n, n, n) grid, C order (z, y, x), off-centre."""
    z, y, x = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    d = np.sqrt((x - 9.3) ** 2 + (y - 10.1) ** 2 + (z - 8.7) ** 2)
    return (d * 10).astype(dtype)


def read_png(path):
    """The pixels of an 8-bit RGB or RGBA PNG (btvol writes RGBA, VTK RGB), without PIL."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, color = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and color in (2, 6)
            channels = 4 if color == 6 else 3
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, stride = zlib.decompress(idat), channels * w
    out, prev = bytearray(), bytearray(stride)
    for r in range(h):
        f, line = raw[r * (stride + 1)], bytearray(raw[r * (stride + 1) + 1:(r + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b, c = prev[i], prev[i - channels] if i >= channels else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        out += line
        prev = line
    return np.frombuffer(bytes(out), np.uint8).reshape(h, w, channels)


def test_render_and_mesh_equal_the_command_line(tmp_path):
    if not CLI:
        pytest.skip("BTVOL_CLI is not set")
    vol = sphere()
    np.save(tmp_path / "s.npy", vol)
    bt = btvol.convolve(vol)
    rgba, depth = bt.render(60.0, (96, 72))
    assert rgba.shape == (72, 96, 4) and rgba.dtype == np.uint8
    assert depth.shape == (72, 96) and np.isfinite(depth).sum() > 500
    png = tmp_path / "cli.png"
    subprocess.run([CLI, "render", str(tmp_path / "s.npy"), "--iso", "60", "--size", "96x72", "-o",
                    str(png)], check=True, capture_output=True)
    assert np.array_equal(read_png(png), rgba), "the CLI's image, byte for byte"
    # Two levels: the same palette and see-through rule (btvol::defaults).
    rgba2, _ = bt.render([40.0, 60.0], (96, 72))
    subprocess.run([CLI, "render", str(tmp_path / "s.npy"), "--iso", "40", "--iso", "60", "--size",
                    "96x72", "-o", str(png)], check=True, capture_output=True)
    assert np.array_equal(read_png(png), rgba2), "two levels: the CLI's image"
    # Meshes: the CLI's OBJ, vertex for vertex and face for face (both in VTK's
    # orientation), every vertex on the surface.
    v, f, n = bt.mesh(60.0)
    assert v.shape[1] == 3 and f.dtype == np.uint32 and n.shape == v.shape
    assert f.max() < len(v) and len(f) > 200
    obj = tmp_path / "m.obj"
    subprocess.run([CLI, "mesh", str(tmp_path / "s.npy"), "--iso", "60", "-o", str(obj)],
                   check=True, capture_output=True)
    lines = obj.read_text().splitlines()
    cli_v = np.array([[float(t) for t in ln.split()[1:4]] for ln in lines if ln.startswith("v ")])
    cli_f = np.array([[int(t.split("/")[0]) - 1 for t in ln.split()[1:4]] for ln in lines
                      if ln.startswith("f ")])
    assert cli_v.shape == v.shape and np.allclose(cli_v, v, rtol=0, atol=1e-6)
    assert np.array_equal(cli_f, f)
    assert np.abs(bt.value(v) - 60.0).max() < 1e-6 * 60
    # Normals point towards lower values (inside this distance field's sphere).
    c = np.array([9.3, 10.1, 8.7])
    assert (np.einsum("ij,ij->i", n, v - c) < 0).mean() > 0.99


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.int16, np.uint32, np.int32, np.float32,
                                   np.float64, np.int64, np.float16, np.int8])
def test_every_dtype_gives_the_same_volume(dtype):
    base = np.round(np.clip(sphere(12, np.float64), 0, 120))  # exact in every dtype
    ref = btvol.convolve(base.astype(np.float32))
    bt = btvol.convolve(base.astype(dtype))
    p = np.array([[5.2, 6.1, 4.9], [1.0, 2.0, 3.0]])
    want = ref.value(p)
    got = bt.value(p)
    tol = 0.1 if dtype == np.float16 else 1e-4
    assert np.allclose(got, want, atol=tol), (dtype, got, want)


def test_orders_and_strides():
    vol = sphere(14)
    bt = btvol.convolve(vol)
    p = np.array([[3.5, 7.25, 9.0], [10.0, 2.0, 6.5]])
    want = bt.value(p)
    # Fortran order is read as (x, y, z): the same memory, the same volume.
    f = np.asfortranarray(vol.transpose(2, 1, 0))
    assert np.array_equal(btvol.convolve(f).value(p), want)
    # A strided view (every sample of a larger array) and a reversed one are copied.
    big = np.zeros((28, 28, 28), np.float32)
    big[::2, ::2, ::2] = vol
    assert np.array_equal(btvol.convolve(big[::2, ::2, ::2]).value(p), want)
    flipped = btvol.convolve(np.ascontiguousarray(vol[:, :, ::-1])[:, :, ::-1])
    assert np.array_equal(flipped.value(p), want)
    # Big-endian samples.
    assert np.allclose(btvol.convolve(vol.astype(">f4")).value(p), want)


def test_spacing_origin_info_and_gradients():
    vol = sphere(16)
    bt = btvol.convolve(vol, spacing=(0.5, 0.25, 2.0), origin=(1.0, -2.0, 3.0), kernel="catmull-rom")
    info = bt.info
    assert info["cubes"] == [15, 15, 15] and info["refinement"] == 1
    assert info["spacing"] == [0.5, 0.25, 2.0] and info["origin"] == [1.0, -2.0, 3.0]
    assert info["kernel"] == "catmull-rom"
    lo, hi = info["bounds"]
    assert lo == [1.0, -2.0, 3.0] and hi == [1.0 + 7.5, -2.0 + 3.75, 3.0 + 30.0]
    # The same field as on the unit grid, at the world point of each voxel point; the
    # gradient per world unit is the one per voxel over the spacing.
    unit = btvol.convolve(vol, kernel="catmull-rom")
    pv = np.array([[9.3, 10.1, 4.2], [3.25, 7.5, 11.0]])
    spacing, origin = np.array([0.5, 0.25, 2.0]), np.array([1.0, -2.0, 3.0])
    v, g = bt.value_gradient(origin + spacing * pv)
    vu, gu = unit.value_gradient(pv)
    assert v.shape == (2,) and g.shape == (2, 3)
    assert np.allclose(v, vu, rtol=1e-12, atol=1e-9) and np.allclose(g, gu / spacing, rtol=1e-9)
    assert abs(vu[0] - 45.0) < 0.1 and abs(gu[0, 2] + 10.0) < 0.1  # 10 |p - c|
    assert "15x15x15 cubes" in repr(bt)


def test_save_load_and_defaults(tmp_path):
    bt = btvol.convolve(sphere(10))
    path = tmp_path / "s.btv"
    bt.save(path)
    back = btvol.load(str(path))
    p = np.array([[4.0, 5.0, 4.5]])
    assert np.array_equal(back.value(p), bt.value(p))
    assert btvol.defaults["kernel"] == "prefiltered-bspline"
    assert bt.info["kernel"] == "prefiltered-bspline"
    with pytest.raises(OSError):
        btvol.load(str(tmp_path / "missing.btv"))
    (tmp_path / "bad.btv").write_bytes(b"BTVOL\0\0\0garbage")
    with pytest.raises(btvol.FormatError):
        btvol.load(str(tmp_path / "bad.btv"))
    # The samples and the recipe: a small file, the same field (on demand), the same
    # image; a loaded BT Volume has no samples to store.
    vol = sphere(20)
    full = btvol.convolve(vol, kernel="catmull-rom", fit="least-squares", boundary="mirror")
    small = tmp_path / "samples.btv"
    full.save(small, store="samples")
    assert small.stat().st_size < 4 * vol.size + 1000
    full.save(tmp_path / "lattice.btv")
    assert small.stat().st_size * 10 < (tmp_path / "lattice.btv").stat().st_size
    back = btvol.load(small)
    q = np.array([[4.0, 5.0, 4.5], [10.2, 9.7, 11.1]])
    assert np.array_equal(back.value(q), full.value(q))
    assert np.array_equal(back.render(45.0, (48, 40))[0], full.render(45.0, (48, 40))[0])
    with pytest.raises(ValueError, match="holds no samples"):
        back.save(tmp_path / "again.btv", store="samples")
    with pytest.raises(ValueError, match="store"):
        full.save(tmp_path / "x.btv", store="zip")


def test_bad_input_is_a_clear_exception():
    vol = sphere(8)
    with pytest.raises(ValueError, match="3-D"):
        btvol.convolve(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="spacing"):
        btvol.convolve(vol, spacing=(1, 1))
    with pytest.raises(ValueError):
        btvol.convolve(vol, spacing=(1.0, float("nan"), 1.0))
    with pytest.raises(ValueError):
        btvol.convolve(vol, spacing=(1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="kernel"):
        btvol.convolve(vol, kernel="sinc")
    with pytest.raises(ValueError, match="boundary"):
        btvol.convolve(vol, boundary="wrap")
    with pytest.raises(ValueError):
        btvol.convolve(np.zeros((1, 5, 5), np.float32))
    nan = vol.copy()
    nan[2, 3, 4] = np.nan
    with pytest.raises(ValueError, match="finite"):
        btvol.convolve(nan)
    with pytest.raises(ValueError, match="not numbers"):
        btvol.convolve(np.zeros((4, 4, 4), dtype=object))
    with pytest.raises(MemoryError):
        btvol.convolve(np.broadcast_to(np.float32(1), (4096, 4096, 4096)))
    bt = btvol.convolve(vol)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        bt.value(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        bt.value(np.array([[0.0, float("inf"), 0.0]]))
    with pytest.raises(ValueError, match="levels"):
        bt.render([1, 2, 3, 4, 5], (8, 8))
    with pytest.raises(ValueError):
        bt.render(30.0, (0, 8))
    with pytest.raises(ValueError):
        bt.mesh(float("nan"))


def test_threads_share_a_volume():
    bt = btvol.convolve(sphere(16))
    want, _ = bt.render(60.0, (64, 48))
    out = [None] * 4

    def work(i):
        out[i] = bt.render(60.0, (64, 48))[0]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(np.array_equal(o, want) for o in out)


def test_a_long_call_releases_the_gil():
    vol = sphere(40)
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.005)

    t = threading.Thread(target=tick)
    t.start()
    start = time.perf_counter()
    btvol.convolve(vol, refinement=2)
    took = time.perf_counter() - start
    stop.set()
    t.join()
    during = [x for x in ticks if start < x < start + took]
    assert took < 0.05 or len(during) >= 3, (took, len(during))


def test_vtk_image_data_round_trip():
    vtk = pytest.importorskip("vtkmodules.vtkCommonDataModel")
    from vtkmodules.util.numpy_support import numpy_to_vtk

    vol = sphere(12)
    img = vtk.vtkImageData()
    img.SetDimensions(12, 12, 12)
    img.SetSpacing(0.5, 0.5, 0.5)
    img.SetOrigin(-1.0, 0.0, 2.0)
    arr = numpy_to_vtk(vol.ravel(), deep=1)
    arr.SetName("d")
    img.GetPointData().SetScalars(arr)
    bt = btvol.convolve(img)
    ref = btvol.convolve(vol, spacing=(0.5, 0.5, 0.5), origin=(-1.0, 0.0, 2.0))
    p = np.array([[1.0, 2.5, 4.75]])
    assert np.array_equal(bt.value(p), ref.value(p))
    pd = bt.to_vtk(60.0)
    v, f, _ = bt.mesh(60.0)
    assert pd.GetNumberOfPoints() == len(v) and pd.GetNumberOfCells() == len(f)
    assert pd.GetPointData().GetNormals().GetNumberOfTuples() == len(v)
    with pytest.raises(ValueError, match="no point array"):
        btvol.convolve(img, array="missing")


def test_ctrl_c_cancels_a_long_convolve():
    import signal

    vol = sphere(96)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            btvol.convolve(vol, kernel="gaussian", radius=6, refinement=3)
        took = time.perf_counter() - start
    finally:
        timer.cancel()
    assert took < 3.0, took


def test_the_example_makes_the_mc_vs_bt_picture(tmp_path):
    pytest.importorskip("vtkmodules.vtkRenderingOpenGL2")
    if not os.environ.get("DISPLAY"):
        pytest.skip("no X display (scripts/test-python.sh runs the suite under Xvfb)")
    example = os.path.join(os.path.dirname(__file__), "..", "examples", "mc_vs_bt.py")
    out = tmp_path / "mc_vs_bt.png"
    r = subprocess.run([sys.executable, example, str(out)], capture_output=True, text=True, check=True)
    assert "FlyingEdges:" in r.stdout and "on the exact surface" in r.stdout
    img = read_png(out)
    h, w = img.shape[:2]
    for half in (img[:, : w // 2], img[:, w // 2:]):
        fg = (np.abs(half[..., :3].astype(int) - half[0, 0, :3].astype(int)).max(axis=2) > 24).mean()
        assert fg > 0.1, fg


def test_sample_surface_points_on_the_exact_surface():
    bt = btvol.convolve(sphere(20))
    p, n = bt.sample_surface(60.0, 4000, seed=7)
    assert p.shape == (4000, 3) and n.shape == (4000, 3)
    v, g = bt.value_gradient(p)
    assert np.abs(v - 60.0).max() < 1e-6  # exact roots (Newton's tolerance), not mesh points
    # Unit normals towards lower values, as the mesh's: minus the exact BT gradient.
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    cos = -(n * g).sum(axis=1) / np.linalg.norm(g, axis=1)
    assert cos.min() > 0.9999
    # Uniform by area on the sphere of radius 6 around (9.3, 10.1, 8.7): the points'
    # mean is the centre, each octant gets its eighth and (Archimedes) the height along
    # any axis is uniform; counts of 500 +- 4.5 binomial standard deviations (21).
    c = np.array([9.3, 10.1, 8.7])
    assert np.abs(np.linalg.norm(p - c, axis=1) - 6.0).max() < 0.05
    assert np.linalg.norm(p.mean(axis=0) - c) < 0.15
    octant = ((p - c) > 0) @ np.array([1, 2, 4])
    for counts in [np.bincount(octant, minlength=8)] + [
            np.histogram((p[:, a] - c[a]) / 6.0, bins=8, range=(-1.0, 1.0))[0] for a in range(3)]:
        assert counts.min() > 405 and counts.max() < 595, counts
    # Deterministic for a seed, another seed gives other points.
    p2, _ = bt.sample_surface(60.0, 4000, seed=7)
    assert np.array_equal(p, p2)
    p3, _ = bt.sample_surface(60.0, 4000, seed=8)
    assert not np.array_equal(p, p3)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="n must be"):
            bt.sample_surface(60.0, bad)
    with pytest.raises(ValueError):
        bt.sample_surface(1e9, 10)  # outside the value range
    with pytest.raises(ValueError):
        bt.sample_surface(float("nan"), 10)


def test_error_driven_meshes_follow_the_tolerance():
    bt = btvol.convolve(sphere(20))
    v, f, _ = bt.mesh(60.0)
    fine_v, fine_f, _ = bt.mesh(60.0, tolerance=btvol.defaults["mesh_tolerance"] / 4)
    assert len(fine_f) > len(f) > 100
    assert np.abs(bt.value(fine_v) - 60.0).max() < 1e-6 * 60
    # Uniform meshes (subdivisions 1..8): about 3x marching cubes' triangles.
    _, uniform_f, _ = bt.mesh(60.0, 1)
    assert len(uniform_f) > 2 * len(f)
    with pytest.raises(ValueError, match="tolerance"):
        bt.mesh(60.0, tolerance=-1.0)
    assert bt.to_vtk(60.0, tolerance=0.2).GetNumberOfCells() <= len(f)


def test_several_levels_in_one_mesh():
    bt = btvol.convolve(sphere(20))
    single = [bt.mesh(iso) for iso in (40.0, 60.0)]
    v, f, n = bt.mesh([40.0, 60.0])
    assert len(v) == sum(len(m[0]) for m in single) and len(f) == sum(len(m[1]) for m in single)
    assert np.array_equal(v[: len(single[0][0])], single[0][0])
    assert np.array_equal(f[len(single[0][1]):], single[1][1] + len(single[0][0]))
    assert f.dtype == np.uint32 and f.max() == len(v) - 1
    pd = bt.to_vtk([40.0, 60.0])
    from vtkmodules.util.numpy_support import vtk_to_numpy

    levels = vtk_to_numpy(pd.GetPointData().GetArray("iso"))
    assert sorted(set(levels.tolist())) == [40.0, 60.0]
    assert (levels == 40.0).sum() == len(single[0][0])
    with pytest.raises(ValueError, match="no iso"):
        bt.mesh([])


def test_pyvista_round_trip():
    pv = pytest.importorskip("pyvista")
    vol = sphere(14)
    grid = pv.ImageData(dimensions=(14, 14, 14), spacing=(0.5, 0.25, 1.0), origin=(1.0, -2.0, 0.5))
    grid.point_data["d"] = vol.ravel()  # x fastest, as numpy's C order (z, y, x)
    bt = btvol.convolve(grid)
    ref = btvol.convolve(vol, spacing=(0.5, 0.25, 1.0), origin=(1.0, -2.0, 0.5))
    p = np.array([[3.2, -0.4, 6.1], [4.0, 0.0, 9.0]])
    assert np.array_equal(bt.value(p), ref.value(p))
    mesh = bt.to_pyvista(50.0)
    v, f, n = ref.mesh(50.0)
    assert isinstance(mesh, pv.PolyData)
    assert mesh.n_points == len(v) and mesh.n_cells == len(f)
    assert np.array_equal(np.asarray(mesh.points), v)
    assert np.array_equal(np.asarray(mesh.point_data["Normals"]), n)
    assert np.array_equal(mesh.faces.reshape(-1, 4)[:, 1:], f)
    assert mesh.bounds[1] <= 1.0 + 0.5 * 13 + 1e-9


def _vtk_image(vol, n, spacing, origin, d):
    """A vtkImageData of `vol` ((k, j, i) C order, `n` samples along i, j, k) with a
    direction matrix."""
    vtkdm = pytest.importorskip("vtkmodules.vtkCommonDataModel")
    from vtkmodules.util.numpy_support import numpy_to_vtk

    img = vtkdm.vtkImageData()
    img.SetDimensions(*n)
    img.SetSpacing(*spacing)
    img.SetOrigin(*origin)
    img.SetDirectionMatrix(*np.asarray(d).ravel())
    img.GetPointData().SetScalars(numpy_to_vtk(vol.ravel(), deep=1))
    return img


def test_direction_flips_and_permutations_are_placed():
    # Index axes (i, j, k) along world (-y, +z, -x): world = origin + D diag(spacing) index.
    d = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    spacing, origin = np.array([0.5, 0.25, 1.0]), np.array([3.0, 4.0, -1.0])
    n = (16, 18, 14)  # samples along i, j, k
    k, j, i = np.meshgrid(*(np.arange(m) for m in n[::-1]), indexing="ij")
    idx = np.stack([i, j, k], axis=-1).astype(np.float64)
    world = origin + (idx * spacing) @ d.T
    c = world.reshape(-1, 3).mean(axis=0) + np.array([0.1, -0.2, 0.05])
    vol = np.linalg.norm(world - c, axis=-1) * 10.0  # (k, j, i): numpy's C order
    bt = btvol.convolve(vol, spacing, origin, d, kernel="catmull-rom")
    lo, hi = world.reshape(-1, 3).min(axis=0), world.reshape(-1, 3).max(axis=0)
    assert np.allclose(bt.info["bounds"][0], lo) and np.allclose(bt.info["bounds"][1], hi)
    assert np.allclose(bt.info["spacing"], [1.0, 0.5, 0.25])  # world x, y, z: k, i, j
    # The same field sampled on btvol's own (axis-aligned) grid gives the same volume.
    axes = [np.arange(lo[a], hi[a] + 1e-9, bt.info["spacing"][a]) for a in range(3)]
    zz, yy, xx = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    ref_vol = np.linalg.norm(np.stack([xx, yy, zz], axis=-1) - c, axis=-1) * 10.0
    ref = btvol.convolve(ref_vol, bt.info["spacing"], lo, kernel="catmull-rom")
    q = c + np.array([[1.0, 0.5, -0.5], [0.0, 0.0, 1.5], [-2.0, 0.3, 0.2]])
    assert np.allclose(bt.value(q), ref.value(q), atol=1e-9)
    assert np.allclose(bt.value(q), np.linalg.norm(q - c, axis=1) * 10.0, rtol=0.02)
    # Fortran order (x fastest as (i, j, k)) places the same way.
    fbt = btvol.convolve(np.asfortranarray(vol.T), spacing, origin, d, kernel="catmull-rom")
    assert np.array_equal(fbt.value(q), bt.value(q))
    # The same through vtkImageData's direction matrix.
    img = _vtk_image(vol, n, spacing, origin, d)
    assert np.array_equal(btvol.convolve(img, kernel="catmull-rom").value(q), bt.value(q))
    vtkdm = pytest.importorskip("vtkmodules.vtkCommonDataModel")
    from vtkmodules.util.numpy_support import numpy_to_vtk

    # An extent that does not start at 0: its first point is origin + D (spacing * min).
    shifted = vtkdm.vtkImageData()
    shifted.SetExtent(3, 3 + n[0] - 1, -2, -2 + n[1] - 1, 5, 5 + n[2] - 1)
    shifted.SetSpacing(*spacing)
    shifted.SetOrigin(*(origin - d @ (spacing * np.array([3, -2, 5]))))
    shifted.SetDirectionMatrix(*d.ravel())
    shifted.GetPointData().SetScalars(numpy_to_vtk(vol.ravel(), deep=1))
    assert np.allclose(btvol.convolve(shifted, kernel="catmull-rom").value(q), bt.value(q),
                       atol=1e-9)
    assert np.array_equal(bt.info["direction"], np.eye(3))
    with pytest.raises(ValueError, match="3x3"):
        btvol.convolve(vol, spacing, origin, [[1, 0], [0, 1]])


def test_a_rotated_direction_is_kept_and_values_are_in_world_space():
    # Rotated about z, with index axis k mirrored: the field is a distance from c.
    a = 0.3
    d = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, -1.0]])
    spacing, origin = np.array([0.5, 0.4, 0.6]), np.array([3.0, 4.0, -1.0])
    n = (16, 18, 14)
    k, j, i = np.meshgrid(*(np.arange(m) for m in n[::-1]), indexing="ij")
    idx = np.stack([i, j, k], axis=-1).astype(np.float64)
    world = origin + (idx * spacing) @ d.T
    c = world.reshape(-1, 3).mean(axis=0)
    vol = np.linalg.norm(world - c, axis=-1) * 10.0
    bt = btvol.convolve(vol, spacing, origin, d, kernel="catmull-rom")
    assert np.allclose(bt.info["direction"], d, atol=1e-12)
    q = c + np.array([[1.0, 0.5, -0.5], [0.0, 0.0, 1.5], [-1.2, 0.3, 0.2]])
    assert np.allclose(bt.value(q), np.linalg.norm(q - c, axis=1) * 10.0, rtol=0.02)
    # The mesh of the sphere of radius 1.5 about c, in world space; normals towards
    # lower values (inward, as VTK's) with the triangles counter-clockwise around them.
    v, f, nrm = bt.mesh(15.0)
    r = np.linalg.norm(v - c, axis=1)
    assert len(v) > 100 and np.abs(r - 1.5).max() < 0.05
    assert (np.einsum("ij,ij->i", nrm, v - c) < 0).all()
    face = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert (np.einsum("ij,ij->i", face, nrm[f[:, 0]]) > 0).mean() > 0.99
    # vtkImageData with the same direction matrix gives the same volume.
    img = _vtk_image(vol, n, spacing, origin, d)
    assert np.array_equal(btvol.convolve(img, kernel="catmull-rom").value(q), bt.value(q))
    sheared = d.copy()
    sheared[0, 1] += 0.3
    with pytest.raises(ValueError, match="orthonormal"):
        btvol.convolve(vol, spacing, origin, sheared)


def test_progress_reports_and_cancels():
    seen = []
    bt = btvol.convolve(sphere(64), kernel="gaussian", radius=4, refinement=2, progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen), seen
    first = seen
    assert all(0.0 <= f <= 1.0 for f in seen)
    for call in (lambda p: bt.mesh([40.0, 60.0], progress=p),
                 lambda p: bt.render(60.0, (160, 120), progress=p),
                 lambda p: bt.sample_surface(60.0, 100, progress=p)):
        seen = []
        call(seen.append)
        assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen), seen
    # The convolution itself reports (the filter is the first tenth), and a False
    # there stops it.
    assert any(0.2 < f < 0.99 for f in first), first
    with pytest.raises(btvol.Cancelled):
        btvol.convolve(sphere(96), kernel="gaussian", radius=6, refinement=3,
                       progress=lambda f: f < 0.3)
    with pytest.raises(btvol.Cancelled):
        bt.save("/nonexistent-dir/never.btv", progress=lambda f: False)
    # False stops the call: btvol.Cancelled, nothing returned.
    with pytest.raises(btvol.Cancelled, match="progress callback"):
        btvol.convolve(sphere(96), kernel="gaussian", radius=6, refinement=3,
                       progress=lambda f: f < 0.05)
    with pytest.raises(btvol.Cancelled):
        bt.mesh(60.0, progress=lambda f: False)
    # An exception the callback raises stops the call and comes back.
    def boom(f):
        if f > 0.0:
            raise RuntimeError("stop here")

    start = time.perf_counter()
    with pytest.raises(RuntimeError, match="stop here"):
        btvol.convolve(sphere(96), kernel="gaussian", radius=6, refinement=3, progress=boom)
    assert time.perf_counter() - start < 3.0
    # None is no callback; other truthy or None returns go on.
    btvol.convolve(sphere(12), progress=None)
    bt.mesh(60.0, progress=lambda f: None)


def test_no_numpy_copy_of_supported_arrays():
    # Supported dtypes in C or Fortran order, or any strides, are read by the Rust side
    # in place (tracemalloc sees numpy's allocations, not Rust's): no copy in numpy.
    # Unsupported ones (float16 here) are converted once to float32, as documented.
    import tracemalloc

    base = sphere(40, np.int16)
    cases = {"C": base, "F": np.asfortranarray(base), "strided": np.zeros((40, 40, 80), np.int16)[:, :, ::2]}
    for name, a in cases.items():
        tracemalloc.start()
        btvol.convolve(a, kernel="tent", storage="on-demand")
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < a.nbytes / 10, (name, peak, a.nbytes)
    tracemalloc.start()
    btvol.convolve(base.astype(np.float16), kernel="tent", storage="on-demand")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak >= base.size * 4, peak  # the float32 conversion
