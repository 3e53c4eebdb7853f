"""PCD point-cloud object models: the reader (ascii and binary), the hull mesh, the import."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from teachbot.datasets import load_dataset, write_dataset
from teachbot.datasets.freiburg import read_freiburg
from teachbot.descriptor import describe
from teachbot.errors import ModelLoadError
from teachbot.geometry import box_mesh, cylinder_mesh, load_model, sample_surface, voxel_downsample
from teachbot.pointcloud import lzf_decompress, read_pcd

# x y z plus the kinds of extra fields PCL writes: a packed colour, a 3-float normal, padding
FIELDS = [("x", "F", 4, 1), ("y", "F", 4, 1), ("z", "F", 4, 1), ("rgb", "F", 4, 1)]
FIELDS += [("normal", "F", 4, 3), ("_", "U", 1, 4), ("intensity", "U", 2, 1)]


def cloud(count=2_000, seed=0):
    """Float32-exact surface points of a 6 × 4 × 10 cm box standing on z = 0."""
    return sample_surface(box_mesh((0.06, 0.04, 0.10)), count, seed).astype(np.float32)


def write_pcd(path, points, encoding="ascii", fields=FIELDS, header_extra="", points_line=None):
    """A PCD v0.7 file as PCL writes it; every non-xyz field gets made-up values."""
    n = len(points)
    names = " ".join(f[0] for f in fields)
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {names}\nSIZE {' '.join(str(f[2]) for f in fields)}\n"
        f"TYPE {' '.join(f[1] for f in fields)}\nCOUNT {' '.join(str(f[3]) for f in fields)}\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {n if points_line is None else points_line}\n{header_extra}DATA {encoding}\n"
    )
    kinds = {"F": "f", "U": "u", "I": "i"}
    dtype = np.dtype([(f"{i}", f"<{kinds[t]}{s}", (c,)) for i, (_, t, s, c) in enumerate(fields)])
    records = np.zeros(n, dtype=dtype)
    for i, (name, *_rest) in enumerate(fields):
        if name in "xyz":
            records[f"{i}"][:, 0] = points[:, "xyz".index(name)]
        else:
            records[f"{i}"] = 7
    if encoding == "binary":
        path.write_bytes(header.encode() + records.tobytes())
    elif encoding == "binary_compressed":  # PCL's layout: one field after another, then LZF
        raw = b"".join(records[f"{i}"].tobytes() for i in range(len(fields)))
        packed = lzf_compress(raw)
        path.write_bytes(header.encode() + struct.pack("<II", len(packed), len(raw)) + packed)
    else:
        rows = []
        for record in records:
            values = [v for i in range(len(fields)) for v in record[f"{i}"].tolist()]
            rows.append(" ".join(f"{v:.9g}" for v in values))
        path.write_text(header + "\n".join(rows) + "\n")
    return path


def lzf_compress(raw: bytes) -> bytes:
    """A greedy LZF compressor (liblzf's format) for writing test files."""
    out, literal, table, i = bytearray(), bytearray(), {}, 0

    def flush():
        while literal:
            chunk = literal[:32]
            out.append(len(chunk) - 1)
            out.extend(chunk)
            del literal[:32]

    while i < len(raw):
        key = raw[i : i + 3]
        j = table.get(key)
        table[key] = i
        if j is not None and len(key) == 3 and i - j <= 8192:
            length = 3
            while i + length < len(raw) and length < 264 and raw[j + length] == raw[i + length]:
                length += 1
            flush()
            back, code = i - j - 1, length - 2
            if code < 7:
                out.append((code << 5) | (back >> 8))
            else:
                out += bytes([(7 << 5) | (back >> 8), code - 7])
            out.append(back & 0xFF)
            i += length
        else:
            literal.append(raw[i])
            i += 1
    flush()
    return bytes(out)


def test_lzf_round_trip_and_corrupt_streams():
    rng = np.random.default_rng(0)
    for raw in (
        rng.bytes(5_000),
        bytes(3_000),
        b"abc" * 700 + rng.bytes(100) + b"xy" * 400,
        cloud(300).tobytes(),
    ):
        packed = lzf_compress(raw)
        assert lzf_decompress(packed, len(raw)) == raw
    assert len(lzf_compress(bytes(3_000))) < 60  # back references (overlapping) were used
    with pytest.raises(ModelLoadError, match="back reference"):
        lzf_decompress(bytes([0x20, 0x05]), 10)  # a reference before the start
    with pytest.raises(ModelLoadError, match="literal run"):
        lzf_decompress(bytes([0x05, 1, 2]), 10)  # a run past the input's end
    with pytest.raises(ModelLoadError, match="not 10"):
        lzf_decompress(bytes([0x01, 1, 2]), 10)
    with pytest.raises(ModelLoadError, match="back reference"):
        lzf_decompress(bytes([0x00, 7, 0xE0, 0xFF, 0x00]), 100)  # a run past `size`


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_read_pcd_returns_the_points(tmp_path, encoding):
    points = cloud()
    read = read_pcd(write_pcd(tmp_path / "box.pcd", points, encoding))
    assert read.shape == (len(points), 3)
    assert np.array_equal(read, points.astype(float))


def test_read_pcd_drops_nan_points_and_reads_doubles(tmp_path):
    points = cloud(200).astype(np.float64)
    points[[3, 50], 1] = np.nan
    fields = [("x", "F", 8, 1), ("y", "F", 8, 1), ("z", "F", 8, 1)]
    for encoding in ("ascii", "binary", "binary_compressed"):
        path = write_pcd(tmp_path / f"{encoding}.pcd", points, encoding, fields)
        read = read_pcd(path)
        assert len(read) == 198
        assert np.allclose(read, np.delete(points, [3, 50], axis=0), atol=1e-9)


@pytest.mark.parametrize("encoding", ["ascii", "binary"])
def test_a_pcd_model_has_its_points_and_their_convex_hull(tmp_path, encoding):
    points = cloud()
    model = load_model(write_pcd(tmp_path / f"box_{encoding}.pcd", points, encoding))
    assert np.array_equal(model.points, points.astype(float))
    assert model.mesh.is_watertight and model.mesh.volume > 0
    assert np.allclose(model.bounds, [points.min(axis=0), points.max(axis=0)])
    # the hull's vertices are points of the cloud, every point lies inside or on it
    on_cloud = (np.abs(model.mesh.vertices[:, None, :] - points[None]).sum(axis=2) == 0).any(1)
    assert on_cloud.all()
    assert (model.mesh.nearest.signed_distance(points[:200]) >= -1e-7).all()
    assert np.allclose(model.downsampled(), voxel_downsample(points))


def broken_files(tmp_path):
    points = cloud(50)
    good = write_pcd(tmp_path / "good.pcd", points, "binary").read_bytes()
    text = write_pcd(tmp_path / "good_ascii.pcd", points, "ascii").read_text()
    xyz = [("x", "F", 4, 1), ("y", "F", 4, 1), ("z", "F", 4, 1)]
    cases = {
        "truncated.pcd": (good[:-10], "truncated"),
        "compressed.pcd": (
            good.replace(b"DATA binary", b"DATA binary_compressed"),
            "compressed data unpacks to",
        ),
        "points.pcd": (text.replace("POINTS 50", "POINTS 49"), "differs from WIDTH"),
        "huge.pcd": (
            text.replace("WIDTH 50", "WIDTH 3000")
            .replace("HEIGHT 1", "HEIGHT 3000")
            .replace("POINTS 50", "POINTS 9000000"),
            "more than 5,000,000",
        ),
        "rows.pcd": (text.rsplit("\n", 2)[0] + "\n", "declares 50 points, the data holds 49"),
        "word.pcd": (text.replace("\n0.", "\nabc 0.", 1), "not a number"),
        "values.pcd": (text.replace(" 7\n", "\n", 1), "values"),
        "noxyz.pcd": (text.replace("FIELDS x y z", "FIELDS x y w"), "no z field"),
        "type.pcd": (text.replace("TYPE F F F F", "TYPE F F F Q"), "unsupported TYPE"),
        "intx.pcd": (text.replace("TYPE F F F F", "TYPE I F F F"), "must be one float"),
        "nodata.pcd": (text.replace("DATA ascii", "DAT ascii"), "unknown PCD header"),
        "binary.pcd": (b"\x00\x01\x02" * 100, "not a PCD file"),
        "encoding.pcd": (text.replace("DATA ascii", "DATA csv"), "unknown PCD DATA"),
        "size.pcd": (text.replace("SIZE 4 4 4 4", "SIZE 4 4 4"), "as many entries"),
        "twice.pcd": (text.replace("WIDTH 50", "WIDTH 50\nWIDTH 50"), "appears twice"),
        "width.pcd": (text.replace("WIDTH 50", "WIDTH fifty"), "must be an integer"),
    }
    far = cloud(50).astype(np.float64)
    far[0, 0] = 5_000.0
    cases["far.pcd"] = (write_pcd(tmp_path / "f.pcd", far, "ascii", xyz).read_text(), "beyond")
    inf = cloud(50).astype(np.float64)
    inf[0, 2] = np.inf
    cases["inf.pcd"] = (write_pcd(tmp_path / "i.pcd", inf, "binary", xyz).read_bytes(), "infinite")
    flat = cloud(50)
    flat[:, 2] = 0.0
    cases["flat.pcd"] = (write_pcd(tmp_path / "fl.pcd", flat, "binary").read_bytes(), "no volume")
    return cases


def test_broken_pcd_files_are_refused_with_their_name(tmp_path):
    for name, (content, problem) in broken_files(tmp_path).items():
        path = tmp_path / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        with pytest.raises(ModelLoadError) as caught:
            load_model(path)
        assert str(path) in str(caught.value), name
        assert problem in str(caught.value), (name, str(caught.value))


@pytest.mark.parametrize("encoding", ["ascii", "binary"])
def test_freiburg_import_with_a_pcd_object_model(tmp_path, encoding, capsys):
    root = tmp_path / "fr"
    (root / "objects").mkdir(parents=True)
    box_mesh((0.20, 0.15, 0.06)).export(root / "objects" / "SmallBoxBase.obj")
    points = sample_surface(cylinder_mesh(0.035, 0.10), 3_000).astype(np.float32)
    write_pcd(root / "objects" / "coffeMensa.pcd", points, encoding)
    lines = [
        "SmallBoxBase_coffeMensa_1: 0.01, 0.02, 0.06; 1, 0, 0, 0 ;",
        "coffeMensa_SmallBoxBase_2: 0.2, 0, 0; 1, 0, 0, 0 ;0.707107, 0.707107, 0, 0  ;",
    ]
    (root / "poses.txt").write_text("\n".join(lines) + "\n")
    (root / "labels.tsv").write_text("SmallBoxBase_coffeMensa_1\t0\ncoffeMensa_SmallBoxBase_2\t4\n")
    result = read_freiburg(root)
    assert result.point_cloud_models == ("coffeMensa",)
    on_top, lying = result.dataset
    assert on_top.object.model == "objects/coffeMensa.pcd"
    # the descriptor sees the cloud's own points
    ref = voxel_downsample(load_model(root / "objects" / "SmallBoxBase.obj").points)
    assert np.allclose(
        on_top.descriptor(), describe(ref, voxel_downsample(points) + np.array([0.01, 0.02, 0.06]))
    )
    # the turned cylinder (lying on its side) stands on the table by its hull: radius up
    assert lying.reference.pose.translation[2] == pytest.approx(points[:, 1].max(), abs=1e-6)
    # written and read back in teachbot's layout, the point cloud travels along
    write_dataset(result.dataset, tmp_path / "out")
    assert (tmp_path / "out" / "objects" / "coffeMensa.pcd").is_file()
    assert np.allclose(load_dataset(tmp_path / "out").descriptors(), result.dataset.descriptors())

    from teachbot.cli import main

    main(["dataset", "import-freiburg", str(root)])
    assert "coffeMensa" in capsys.readouterr().err
    main(["dataset", "import-freiburg", str(root), "--json"])
    assert json.loads(capsys.readouterr().out)["point_cloud_models"] == ["coffeMensa"]
