"""Tests of the Qualisys marker-file readers and writers (gaitwatch_lib.io.qualisys)."""

from __future__ import annotations

import datetime as dt
import os
import struct

import numpy as np
import pytest
import scipy.io

from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.paths import shared_dir
from gaitwatch_lib.io.c3d import read_c3d
from gaitwatch_lib.io.markers import MarkerData, MarkerNotFoundError
from gaitwatch_lib.io.qtm_mat import mat_variable_name, read_qtm_mat, write_qtm_mat
from gaitwatch_lib.io.qtm_tsv import read_qtm_tsv, write_qtm_tsv
from gaitwatch_lib.io.qualisys import read_markers

QTM_DIR = shared_dir() / "data" / "real" / "qtm"


def real_file(name):
    p = QTM_DIR / name
    if not p.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"real data {p} missing on CI")
        pytest.skip(f"real data {p} not present")
    return p


def make_markers(n_markers=3, n_frames=50, seed=0, gaps=True, first_frame=1):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-1500, 1500, size=(n_markers, n_frames, 3)).round(3)
    if gaps:
        pos[1, 10:14] = np.nan
        pos[0, 0] = np.nan
        pos[-1, -1] = np.nan
    res = rng.uniform(0.5, 3, size=(n_markers, n_frames))
    res[np.isnan(pos).any(axis=2)] = np.nan
    labels = ("right_lo_shank", "right_up_shank", "left_up_thigh", "back_hip", "m5")[:n_markers]
    return MarkerData(labels=labels, positions_mm=pos, rate_hz=200.0, first_frame=first_frame,
                      timestamp=dt.datetime(2014, 2, 5, 18, 18, 3, 250000), residuals_mm=res)


# ---------------------------------------------------------------- MarkerData

def test_marker_lookup_and_missing_label_message():
    m = make_markers()
    np.testing.assert_array_equal(m.marker("left_up_thigh"), m.positions_mm[2])
    assert m.gap_fraction("right_up_shank") == pytest.approx(4 / 50)
    with pytest.raises(MarkerNotFoundError) as exc:
        m.marker("left_up_thig")
    msg = str(exc.value)
    assert "'left_up_thig'" in msg and "did you mean 'left_up_thigh'" in msg
    for lab in m.labels:
        assert lab in msg
    assert isinstance(exc.value, KeyError) and isinstance(exc.value, ValueError)


def test_time_axis_starts_at_first_frame():
    m = make_markers(first_frame=11)
    assert m.time_s[0] == pytest.approx(10 / 200.0)
    assert np.allclose(np.diff(m.time_s), 1 / 200.0)


def test_bad_shape_rejected():
    with pytest.raises(ValueError, match="positions_mm has shape"):
        MarkerData(("a", "b"), np.zeros((1, 4, 3)), 100.0)
    with pytest.raises(ValueError, match="rate_hz"):
        MarkerData(("a",), np.zeros((1, 4, 3)), 0.0)


# ---------------------------------------------------------------- MAT

def test_mat_roundtrip_exact_and_layout(tmp_path):
    m = make_markers(first_frame=7)
    p = tmp_path / "2014_walk.mat"
    write_qtm_mat(m, p)
    raw = scipy.io.loadmat(p)
    names = [k for k in raw if not k.startswith("__")]
    assert names == ["qtm_2014_walk"]
    s = raw["qtm_2014_walk"][0, 0]
    lab = s["Trajectories"][0, 0]["Labeled"][0, 0]
    assert lab["Data"].shape == (3, 4, 50)
    assert lab["Labels"].shape == (1, 3) and lab["Labels"].dtype == object
    assert np.isnan(lab["Data"][1, :, 10]).all()
    r = read_qtm_mat(p)
    assert r.kind == "qtm-mat" and r.labels == m.labels and r.first_frame == 7
    np.testing.assert_array_equal(r.positions_mm, m.positions_mm)  # exact, NaN in the same places
    np.testing.assert_array_equal(r.residuals_mm, m.residuals_mm)
    assert r.rate_hz == 200.0
    assert r.timestamp == dt.datetime(2014, 2, 5, 18, 18, 3, 250000)
    assert r.types.shape == (3, 50) and r.types[1, 10] == 0 and r.types[1, 9] == 1
    assert read_markers(p).kind == "qtm-mat"


def test_mat_writer_is_deterministic_and_refuses_overwrite(tmp_path):
    m = make_markers()
    a, b = tmp_path / "a" / "trial.mat", tmp_path / "b" / "trial.mat"
    write_qtm_mat(m, a)
    write_qtm_mat(m, b)
    assert a.read_bytes() == b.read_bytes()
    with pytest.raises(FileExistsError):
        write_qtm_mat(m, a)
    write_qtm_mat(m, a, overwrite=True)
    with pytest.raises(ValueError, match="version"):
        write_qtm_mat(m, tmp_path / "x.mat", version="7.3")


def test_mat_variable_name():
    assert mat_variable_name("walk01.mat") == "walk01"
    assert mat_variable_name("01 walk-fast.mat") == "qtm_01_walk_fast"


def _qtm_struct_without_labeled(count_zero):
    traj = {"Unidentified": {"Count": 2.0, "Data": np.zeros((2, 4, 5))}}
    if count_zero:
        traj["Labeled"] = {"Count": 0.0, "Labels": np.empty((1, 0), dtype=object),
                           "Data": np.zeros((0, 4, 5))}
    return {"File": "x.qtm", "Timestamp": "2020-01-01, 10:00:00.000\t1.0", "StartFrame": 1.0,
            "Frames": 5.0, "FrameRate": 100.0, "Trajectories": traj}


@pytest.mark.parametrize("count_zero", [False, True])
def test_mat_without_labelled_trajectories(tmp_path, count_zero):
    p = tmp_path / "nolab.mat"
    scipy.io.savemat(p, {"nolab": _qtm_struct_without_labeled(count_zero)})
    with pytest.raises(FileFormatError) as exc:
        read_qtm_mat(p)
    msg = str(exc.value)
    assert str(p) in msg and "no labelled trajectories" in msg
    assert "Unidentified" in msg and "FrameRate" in msg


def test_mat_not_a_qtm_export(tmp_path):
    p = tmp_path / "other.mat"
    scipy.io.savemat(p, {"a": np.ones(3), "b": np.zeros(2)})
    with pytest.raises(FileFormatError, match="not a QTM MAT export.*'a', 'b'"):
        read_qtm_mat(p)


# ---------------------------------------------------------------- MAT v7.3 (HDF5)

def _h5_char(g, name, text):
    d = g.create_dataset(name, data=np.array([ord(c) for c in text], dtype=np.uint16).reshape(-1, 1))
    d.attrs["MATLAB_class"] = np.bytes_("char")
    d.attrs["MATLAB_int_decode"] = np.int32(2)
    return d


def _h5_double(g, name, arr):
    """A MATLAB double array: HDF5 holds it with the dimensions reversed."""
    arr = np.atleast_2d(np.asarray(arr, dtype=float))
    d = g.create_dataset(name, data=arr.T)
    d.attrs["MATLAB_class"] = np.bytes_("double")
    return d


def build_v73_qtm_mat(path, var, labels, data_mlab, rate, start_frame, stamp):
    """A file laid out as MATLAB -v7.3 saves a QTM struct (512-byte user block, refs for cells)."""
    import h5py

    with h5py.File(path, "w", userblock_size=512) as f:
        refs = f.create_group("#refs#")
        s = f.create_group(var)
        s.attrs["MATLAB_class"] = np.bytes_("struct")
        _h5_char(s, "File", "C:\\data\\" + var + ".qtm")
        _h5_char(s, "Timestamp", stamp)
        _h5_double(s, "StartFrame", start_frame)
        _h5_double(s, "Frames", data_mlab.shape[2])
        _h5_double(s, "FrameRate", rate)
        t = s.create_group("Trajectories")
        t.attrs["MATLAB_class"] = np.bytes_("struct")
        lab = t.create_group("Labeled")
        lab.attrs["MATLAB_class"] = np.bytes_("struct")
        _h5_double(lab, "Count", len(labels))
        ref_list = []
        for k, name in enumerate(labels):
            ref_list.append(_h5_char(refs, f"l{k}", name).ref)
        cell = lab.create_dataset("Labels", data=np.array(ref_list, dtype=h5py.ref_dtype)
                                  .reshape(len(labels), 1))  # MATLAB 1 x n, reversed
        cell.attrs["MATLAB_class"] = np.bytes_("cell")
        d = lab.create_dataset("Data", data=np.transpose(data_mlab, (2, 1, 0)))
        d.attrs["MATLAB_class"] = np.bytes_("double")
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 "
                 b"HDF5 schema 1.00 .".ljust(116, b" "))


def test_v73_reader_on_hdf5_built_file(tmp_path):
    m = make_markers(n_markers=2, n_frames=6)
    data = np.empty((2, 4, 6))
    data[:, :3, :] = np.transpose(m.positions_mm, (0, 2, 1))
    data[:, 3, :] = m.residuals_mm
    p = tmp_path / "trial73.mat"
    build_v73_qtm_mat(p, "trial73", m.labels, data, 150.0, 3, "2021-03-04, 05:06:07.089\t12.5")
    r = read_markers(p)
    assert r.kind == "qtm-mat"
    assert r.labels == m.labels
    assert r.rate_hz == 150.0 and r.first_frame == 3 and r.n_frames == 6
    assert r.timestamp == dt.datetime(2021, 3, 4, 5, 6, 7, 89000) and r.clock_s == 12.5
    np.testing.assert_array_equal(r.positions_mm, m.positions_mm)
    np.testing.assert_array_equal(r.residuals_mm, m.residuals_mm)
    # X of marker 2 at frame 2 as MATLAB indexes it: Data(2, 1, 2)
    assert r.marker(m.labels[1])[1, 0] == data[1, 0, 1]


# ---------------------------------------------------------------- TSV

@pytest.mark.parametrize("layout", ["new", "old"])
def test_tsv_roundtrip(tmp_path, layout):
    m = make_markers(n_markers=4, n_frames=40, first_frame=5)
    p = tmp_path / f"t_{layout}.tsv"
    write_qtm_tsv(m, p, layout=layout)
    raw = p.read_bytes()
    assert raw.count(b"\r\n") == raw.count(b"\n")  # CRLF everywhere
    text = raw.decode()
    assert ("TRAJECTORY_TYPES" in text) == (layout == "new")
    col_line = [ln for ln in text.split("\r\n") if ln.startswith("Frame\t")][0]
    assert col_line.endswith("\t") == (layout == "new")
    first_row = text.split("\r\n")[12 if layout == "new" else 11].split("\t")
    assert first_row[0] == "5"
    assert float(first_row[1]) == pytest.approx((4 if layout == "new" else 5) / 200.0)
    r = read_qtm_tsv(p)
    assert r.kind == "qtm-tsv" and r.labels == m.labels and r.first_frame == 5
    assert r.n_frames == 40 and r.rate_hz == 200.0
    np.testing.assert_array_equal(np.isnan(r.positions_mm), np.isnan(m.positions_mm))
    ok = ~np.isnan(m.positions_mm)
    assert np.max(np.abs(r.positions_mm[ok] - m.positions_mm[ok])) <= 0.0005
    expect_ts = dt.datetime(2014, 2, 5, 18, 18, 3, 250000 if layout == "new" else 0)
    assert r.timestamp == expect_ts
    # missing markers: empty cells (new) or 0.000 triplets (old)
    row_gap = text.split("\r\n")[(12 if layout == "new" else 11) + 10].split("\t")
    assert row_gap[2 + 3:2 + 6] == (["", "", ""] if layout == "new" else ["0.000"] * 3)


def test_tsv_writer_deterministic(tmp_path):
    m = make_markers()
    write_qtm_tsv(m, tmp_path / "a.tsv")
    write_qtm_tsv(m, tmp_path / "b.tsv")
    assert (tmp_path / "a.tsv").read_bytes() == (tmp_path / "b.tsv").read_bytes()
    with pytest.raises(FileExistsError):
        write_qtm_tsv(m, tmp_path / "a.tsv")


HEADER = ("NO_OF_FRAMES\t{nf}\r\nNO_OF_CAMERAS\t7\r\nNO_OF_MARKERS\t{nm}\r\nFREQUENCY\t100\r\n"
          "NO_OF_ANALOG\t0\r\nANALOG_FREQUENCY\t0\r\nDESCRIPTION\t--\r\n"
          "TIME_STAMP\t2014-06-17, 08:53:44\t912.5\r\nDATA_INCLUDED\t{inc}\r\n"
          "MARKER_NAMES\ta\tb\r\n")


def _write(tmp_path, text, name="x.tsv"):
    p = tmp_path / name
    p.write_bytes(text.encode())
    return p


def test_tsv_without_column_line_and_frame_columns(tmp_path):
    rows = "1.000\t2.000\t3.000\t0.000\t0.000\t0.000\r\n4.000\t5.000\t6.000\t7.000\t\t9.000\r\n"
    p = _write(tmp_path, HEADER.format(nf=2, nm=2, inc="3D") + rows)
    r = read_qtm_tsv(p)
    assert r.first_frame == 1 and r.n_frames == 2
    np.testing.assert_array_equal(r.marker("a"), [[1, 2, 3], [4, 5, 6]])
    assert np.isnan(r.marker("b")).all()  # zeros and an empty cell are missing
    assert r.gap_fraction("b") == 1.0 and r.types is None


def test_tsv_6d_export_rejected(tmp_path):
    text = HEADER.format(nf=1, nm=2, inc="6D").replace("MARKER_NAMES\ta\tb\r\n", "BODY_NAMES\tpelvis\r\n")
    p = _write(tmp_path, text + "1\t0.0\t1\t2\t3\t0\t0\t0\r\n")
    with pytest.raises(FileFormatError, match=r"line 9: DATA_INCLUDED is '6D': this is not a 3D marker"):
        read_qtm_tsv(p)


def test_tsv_wrong_column_count_names_line(tmp_path):
    rows = "1\t0.01\t1\t2\t3\t4\t5\t6\r\n2\t0.02\t1\t2\t3\t4\t5\r\n"
    p = _write(tmp_path, HEADER.format(nf=2, nm=2, inc="3D") + rows)
    with pytest.raises(FileFormatError) as exc:
        read_qtm_tsv(p)
    msg = str(exc.value)
    assert str(p) in msg and "line 12: 7 columns; expected 8" in msg


def test_tsv_frame_count_mismatch(tmp_path):
    rows = "1\t0.01\t1\t2\t3\t4\t5\t6\r\n"
    p = _write(tmp_path, HEADER.format(nf=3, nm=2, inc="3D") + rows)
    with pytest.raises(FileFormatError, match="line 1: NO_OF_FRAMES is 3 but the file has 1 data rows"):
        read_qtm_tsv(p)


def test_tsv_marker_count_mismatch_and_missing_frequency(tmp_path):
    rows = "1\t0.01\t1\t2\t3\t4\t5\t6\r\n"
    p = _write(tmp_path, HEADER.format(nf=1, nm=3, inc="3D") + rows)
    with pytest.raises(FileFormatError, match="NO_OF_MARKERS is 3 but MARKER_NAMES .* lists 2"):
        read_qtm_tsv(p)
    p = _write(tmp_path, HEADER.format(nf=1, nm=2, inc="3D").replace("FREQUENCY\t100\r\n", "") + rows)
    with pytest.raises(FileFormatError, match="no FREQUENCY"):
        read_qtm_tsv(p)


def test_tsv_non_number_cell(tmp_path):
    rows = "1\t0.01\t1\t2\tabc\t4\t5\t6\r\n"
    p = _write(tmp_path, HEADER.format(nf=1, nm=2, inc="3D") + rows)
    with pytest.raises(FileFormatError, match="line 11: 'abc' is not a number"):
        read_qtm_tsv(p)


def test_random_binary_file_rejected(tmp_path):
    p = tmp_path / "noise.bin"
    p.write_bytes(np.random.default_rng(3).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    with pytest.raises(FileFormatError, match="supported: QTM MAT"):
        read_markers(p)
    q = tmp_path / "noise.tsv"
    q.write_bytes(p.read_bytes())
    with pytest.raises(FileFormatError):
        read_markers(q)


# ---------------------------------------------------------------- real files

def test_real_tsv_old_layout_first_row():
    p = real_file("qtm2014_two_markers_120hz.tsv")
    m = read_markers(p)
    assert (m.kind, m.n_markers, m.n_frames, m.rate_hz) == ("qtm-tsv", 2, 720, 120.0)
    assert m.labels == ("RIGHT_KNEE", "right_ankle") and m.n_cameras == 7
    # first data row of the file: 1 0.00833 1440.857 2052.804 474.694 1501.102 2073.985 102.815
    row = p.read_text().splitlines()[11].split("\t")
    np.testing.assert_allclose(m.positions_mm[:, 0, :].reshape(-1), [float(x) for x in row[2:8]])
    np.testing.assert_allclose(m.marker("right_ankle")[0], [1501.102, 2073.985, 102.815])
    assert m.timestamp == dt.datetime(2014, 6, 17, 8, 53, 44)


def test_real_tsv_new_layout_last_row():
    p = real_file("qtm2026_sit_to_stand_100hz.tsv")
    m = read_markers(p)
    assert (m.kind, m.n_markers, m.n_frames, m.rate_hz) == ("qtm-tsv", 15, 2000, 100.0)
    assert m.types.shape == (15,) and set(m.types) == {"Measured"}
    np.testing.assert_allclose(m.marker("New 0000")[0], [819.834, 277.770, 22.421])
    last = p.read_text().splitlines()[-1].split("\t")
    assert int(last[0]) == 2000
    np.testing.assert_allclose(m.positions_mm[-1, -1], [float(x) for x in last[-3:]])
    assert m.timestamp == dt.datetime(2026, 1, 19, 10, 19, 43, 755000)


def test_real_c3d():
    p = real_file("qtm_2_17_55_markers_200hz.c3d")
    m = read_markers(p)
    assert (m.kind, m.n_markers, m.n_frames, m.rate_hz) == ("c3d", 55, 340, 200.0)
    assert m.labels[:4] == ("L_IAS", "L_IPS", "R_IPS", "R_IAS")
    assert m.first_frame == 705  # header words 4 and 5: 705 .. 1044
    # frame 1, point 1 straight from the bytes: data block 29, floats
    raw = p.read_bytes()
    x, y, z, w = struct.unpack_from("<4f", raw, 512 * 28)
    np.testing.assert_allclose(m.positions_mm[0, 0], [x, y, z])
    # the second frame starts after 55 points x 4 + 69 analog x 10 values
    x2 = struct.unpack_from("<f", raw, 512 * 28 + 4 * (55 * 4 + 690))[0]
    assert m.positions_mm[0, 1, 0] == pytest.approx(x2)
    assert 0 < np.nanmedian(m.residuals_mm) < 5  # residuals of a few mm
    assert np.abs(np.nanmean(m.positions_mm[:, :, 2])) > 100  # Z up, markers above the floor


def test_truncated_c3d(tmp_path):
    src = real_file("qtm_2_17_55_markers_200hz.c3d").read_bytes()
    p = tmp_path / "cut.c3d"
    p.write_bytes(src[: len(src) // 2])
    with pytest.raises(FileFormatError, match=r"truncated: 340 frames .* \(168 complete frames\)"):
        read_c3d(p)
    q = tmp_path / "tiny.c3d"
    q.write_bytes(src[:700])
    with pytest.raises(FileFormatError, match="too short"):
        read_c3d(q)


# ---------------------------------------------------------------- synthetic C3D

def _f32(x, proc):
    if proc == 86:
        return struct.pack(">f", x)
    b = struct.pack("<f", x)
    if proc == 85:  # DEC: IEEE * 4, 16-bit words swapped
        b = struct.pack("<f", x * 4.0)
        b = b[2:4] + b[0:2]
    return b


def build_c3d(path, pos, labels, rate, scale, proc=84, first_frame=1, analog_used=2,
              analog_per_frame=3, invalid=None, trial_start=None):
    e = ">" if proc == 86 else "<"
    n, nf = pos.shape[:2]
    h16 = lambda v: struct.pack(f"{e}h", v)  # noqa: E731

    def entry(name, gid, body, last=False):
        nm = name.encode()
        return struct.pack("bb", len(nm), gid) + nm + h16(0 if last else 2 + len(body)) + body

    def par(name, gid, kind, dims, data, last=False):
        return entry(name, gid, struct.pack("bB", kind, len(dims)) + bytes(dims) + data + b"\x00", last)

    width = max(len(lb) for lb in labels)
    lab = b"".join(lb.encode().ljust(width) for lb in labels)
    data_start = 4
    params = (entry("POINT", -1, b"\x00") + entry("ANALOG", -2, b"\x00")
              + par("USED", 1, 2, [], h16(n)) + par("SCALE", 1, 4, [], _f32(scale, proc))
              + par("RATE", 1, 4, [], _f32(rate, proc)) + par("DATA_START", 1, 2, [], h16(data_start))
              + par("FRAMES", 1, 2, [], h16(nf)) + par("LABELS", 1, -1, [width, n], lab)
              + par("USED", 2, 2, [], h16(analog_used))
              + par("RATE", 2, 4, [], _f32(rate * analog_per_frame, proc), last=True))
    if trial_start is not None:  # 32-bit first/last frame as two 16-bit words
        params = params[:-len(par("RATE", 2, 4, [], _f32(rate * analog_per_frame, proc), last=True))]
        params += par("RATE", 2, 4, [], _f32(rate * analog_per_frame, proc))
        params += entry("TRIAL", -3, b"\x00")
        for name, frame in (("ACTUAL_START_FIELD", trial_start), ("ACTUAL_END_FIELD", trial_start + nf - 1)):
            words = struct.pack(f"{e}HH", frame & 0xFFFF, frame >> 16)
            params += par(name, 3, 2, [2], words, last=name.startswith("ACTUAL_END"))
    psec = (bytes([1, 0x50, 2, proc]) + params).ljust(2 * 512, b"\x00")
    head = bytearray(512)
    head[0:2] = bytes([2, 0x50])
    head[2:4] = struct.pack(f"{e}H", n)
    head[4:6] = struct.pack(f"{e}H", analog_used * analog_per_frame)
    head[6:10] = struct.pack(f"{e}HH", first_frame, min(first_frame + nf - 1, 0xFFFF))
    head[12:16] = _f32(scale, proc)
    head[16:18] = struct.pack(f"{e}H", data_start)
    head[18:20] = struct.pack(f"{e}H", analog_per_frame)
    head[20:24] = _f32(rate, proc)
    body = bytearray()
    for k in range(nf):
        for i in range(n):
            bad = invalid is not None and invalid[i, k]
            word = -1 if bad else (3 << 8) | 7  # 3 cameras, residual 7 * |scale|
            if scale < 0:
                for v in pos[i, k]:
                    body += _f32(float(v), proc)
                body += _f32(float(word), proc)
            else:
                body += struct.pack(f"{e}3h", *np.rint(pos[i, k] / scale).astype(int)) + h16(word)
        for a in range(analog_used * analog_per_frame):
            body += _f32(1234.5, proc) if scale < 0 else h16(999)
    path.write_bytes(bytes(head) + psec + bytes(body))


@pytest.mark.parametrize("proc", [84, 85, 86])
@pytest.mark.parametrize("scale", [-0.1, 0.1])
def test_synthetic_c3d_formats(tmp_path, proc, scale):
    rng = np.random.default_rng(proc)
    pos = np.round(rng.uniform(-800, 800, size=(3, 8, 3)), 1)
    invalid = np.zeros((3, 8), bool)
    invalid[1, 2:4] = True
    p = tmp_path / f"s_{proc}.c3d"
    build_c3d(p, pos, ["HEEL", "TOE", "KNEE_LAT"], 100.0, scale, proc=proc, first_frame=12,
              invalid=invalid)
    m = read_c3d(p)
    assert m.labels == ("HEEL", "TOE", "KNEE_LAT") and m.first_frame == 12
    assert m.rate_hz == pytest.approx(100.0) and m.n_frames == 8
    expect = pos.copy()
    expect[invalid] = np.nan
    np.testing.assert_allclose(m.positions_mm, expect, atol=1e-3 if scale < 0 else 0.051)
    np.testing.assert_array_equal(np.isnan(m.residuals_mm), invalid)
    assert np.nanmax(m.residuals_mm) == pytest.approx(0.7)


def test_c3d_unsupported_processor(tmp_path):
    p = tmp_path / "p.c3d"
    build_c3d(p, np.zeros((1, 2, 3)), ["A"], 100.0, -1.0)
    raw = bytearray(p.read_bytes())
    raw[512 + 3] = 90
    p.write_bytes(bytes(raw))
    with pytest.raises(FileFormatError, match="processor type 90: supported are 84 .Intel."):
        read_c3d(p)


def test_c3d_trial_fields_give_32_bit_first_frame(tmp_path):
    pos = np.arange(2 * 5 * 3, dtype=float).reshape(2, 5, 3)
    p = tmp_path / "long.c3d"
    build_c3d(p, pos, ["A", "B"], 100.0, -1.0, first_frame=65535, trial_start=70000)
    m = read_c3d(p)
    assert m.first_frame == 70000 and m.n_frames == 5
    np.testing.assert_allclose(m.positions_mm, pos)


@pytest.mark.parametrize("name,layout", [("qtm2014_two_markers_120hz.tsv", "old"),
                                         ("qtm2026_sit_to_stand_100hz.tsv", "new")])
def test_real_tsv_rewritten_byte_identical(tmp_path, name, layout):
    src = real_file(name)
    m = read_qtm_tsv(src)
    out = write_qtm_tsv(m, tmp_path / name, layout=layout)
    assert out.read_bytes() == src.read_bytes()


# ---------------------------------------------------------------- bad input

def test_tsv_with_a_byte_order_mark_reads(tmp_path):
    m = make_markers(gaps=False)
    p = write_qtm_tsv(m, tmp_path / "a.tsv")
    q = tmp_path / "bom.tsv"
    q.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    np.testing.assert_array_equal(read_markers(q).positions_mm, read_markers(p).positions_mm)


def test_tsv_frequency_contradicting_the_time_column(tmp_path):
    p = write_qtm_tsv(make_markers(gaps=False), tmp_path / "a.tsv")
    text = p.read_text().replace("FREQUENCY\t200", "FREQUENCY\t20")
    assert "FREQUENCY\t20\n" in text
    p.write_text(text)
    with pytest.raises(FileFormatError, match=r"line 14: Time goes from 0.0 to 0.005 s.* FREQUENCY contradicts the Time column"):
        read_qtm_tsv(p)


def test_tsv_repeated_labels_and_non_finite_cells(tmp_path):
    rows = "1\t0.01\t1\t2\t3\t4\t5\t6\r\n"
    p = _write(tmp_path, HEADER.format(nf=1, nm=2, inc="3D").replace("\ta\tb", "\ta\ta") + rows)
    with pytest.raises(FileFormatError, match="label 'a' is given to markers 1 and 2"):
        read_qtm_tsv(p)
    p = _write(tmp_path, HEADER.format(nf=1, nm=2, inc="3D") + rows.replace("\t3\t", "\t1e400\t"))
    with pytest.raises(FileFormatError, match="line 11, column 5: '1e400' is not a finite number"):
        read_qtm_tsv(p)


def test_tsv_mixed_encodings_refused_latin1_read(tmp_path):
    rows = "1\t0.01\t1\t2\t3\t4\t5\t6\r\n"
    text = HEADER.format(nf=1, nm=2, inc="3D") + rows
    p = tmp_path / "x.tsv"
    p.write_bytes(text.replace("\ta\tb", "\tKnie_\xe4\tb").encode("latin-1"))  # Latin-1 throughout
    assert read_qtm_tsv(p).labels == ("Knie_ä", "b")
    p.write_bytes(text.replace("\ta\tb", "\tKnie_ä\tb").encode("utf-8").replace(b"\tb\r", b"\t\xe4\r"))
    with pytest.raises(FileFormatError, match="line 10: the byte 0xe4 is not UTF-8.*mixed encodings"):
        read_qtm_tsv(p)


def _c3d_next_offset(raw, name):
    """Byte offset of the 'next' word of the first parameter called ``name`` in a build_c3d file."""
    i = raw.index(name.encode(), 512)
    return i + len(name)


def test_c3d_parameter_loop_is_refused(tmp_path):
    p = tmp_path / "loop.c3d"
    build_c3d(p, np.zeros((1, 2, 3)), ["A"], 100.0, -1.0)
    raw = bytearray(p.read_bytes())
    off = _c3d_next_offset(raw, "SCALE")
    struct.pack_into("<h", raw, off, -(2 + len("SCALE")))  # 'next' of SCALE points at SCALE itself
    p.write_bytes(bytes(raw))
    with pytest.raises(FileFormatError, match="the 'next' pointer of parameter SCALE .* points backwards"):
        read_c3d(p)


def test_c3d_float_data_read_as_integers_is_refused(tmp_path):
    p = tmp_path / "f.c3d"
    build_c3d(p, np.full((2, 30, 3), 100.0), ["A", "B"], 100.0, -0.5)
    raw = bytearray(p.read_bytes())
    for off in (_c3d_next_offset(raw, "SCALE") + 2 + 2, 12):  # the parameter's value, then header word 7-8
        struct.pack_into("<f", raw, off, 0.5)
    p.write_bytes(bytes(raw))
    with pytest.raises(FileFormatError, match="beyond the 30 frames .* POINT:SCALE's sign"):
        read_c3d(p)


def test_mat_repeated_labels_and_bad_frame_rate(tmp_path):
    m = MarkerData(("a", "b"), np.ones((2, 4, 3)), 100.0)
    p = write_qtm_mat(m, tmp_path / "t.mat")
    mat = scipy.io.loadmat(p, squeeze_me=False, struct_as_record=True)
    s = mat["t"]
    s[0, 0]["Trajectories"][0, 0]["Labeled"][0, 0]["Labels"] = np.array([["a", "a"]], dtype=object)
    scipy.io.savemat(tmp_path / "dup.mat", {"dup": s})
    with pytest.raises(FileFormatError, match="Labels: label 'a' is given to markers 1 and 2"):
        read_qtm_mat(tmp_path / "dup.mat")
    s[0, 0]["Trajectories"][0, 0]["Labeled"][0, 0]["Labels"] = np.array([["a", "b"]], dtype=object)
    s[0, 0]["FrameRate"] = np.array([[np.inf]])
    scipy.io.savemat(tmp_path / "inf.mat", {"inf": s})
    with pytest.raises(FileFormatError, match="FrameRate is inf"):
        read_qtm_mat(tmp_path / "inf.mat")
