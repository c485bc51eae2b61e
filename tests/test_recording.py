"""GaitWatch .mat and SD-dump readers and writers, channel 23."""

import datetime as dt

import numpy as np
import pytest
import scipy.io

from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.recording import (GaitWatchRecording, demultiplex_magnetometer, header_table, make_header,
    multiplex_magnetometer, read_gaitwatch_mat, read_recording, read_sd_dump, remove_spikes, split_magnetometer,
    write_gaitwatch_mat, write_sd_dump)


@pytest.fixture
def rec():
    rng = np.random.default_rng(7)
    n = 777  # not a multiple of the 256-value block
    counts = rng.integers(-32768, 32767, (n, 23), endpoint=True).astype(np.int16)
    header = make_header(n, 200, dt.datetime(2014, 2, 5, 18, 18, 7), file_number=1340,
                         trig_int=12, trig_dur=3, rec_mode=2, mag_set=(1, 2, 3, 4))
    return GaitWatchRecording(header, counts)


def test_mat_round_trip_is_exact(rec, tmp_path):
    path = write_gaitwatch_mat(rec, tmp_path / "GaitWatch_1340.mat")
    back = read_gaitwatch_mat(path)
    assert np.array_equal(back.counts, rec.counts)
    assert back.counts.dtype == np.int16
    assert back.header == rec.header.__class__(**{**rec.header.__dict__, "file_name": "GaitWatch_1340.mat"})
    assert back.header.start == dt.datetime(2014, 2, 5, 18, 18, 7)
    assert back.fs_hz == 200 and back.n_samples == 777


def test_mat_layout_is_the_labs(rec, tmp_path):
    path = write_gaitwatch_mat(rec, tmp_path / "a.mat")
    mat = scipy.io.loadmat(path)
    assert mat["data"].dtype == np.int16 and mat["data"].shape == (777, 23)
    fh = mat["FileHeader"][0, 0]
    assert int(fh["NSamples"].item()) == 777 * 23  # values, not rows
    assert fh["ChannelNames"].shape == (23,) or fh["ChannelNames"].shape[0] == 23
    for name in ("length", "version", "NChannels", "time_begin", "time_end", "firstBlock", "lastBlock",
                 "FileNumber", "Fileprefix", "TrigInt", "TrigDur", "SampFreq", "RecMode", "Mag_set",
                 "ACC_set", "IMU_set", "ChannelNames", "ScaleFactors", "Offsets", "FileName"):
        assert name in fh.dtype.names


def test_writer_is_deterministic(rec, tmp_path):
    a = write_gaitwatch_mat(rec, tmp_path / "one" / "x.mat")
    b = write_gaitwatch_mat(rec, tmp_path / "two" / "x.mat")
    assert a.read_bytes() == b.read_bytes()


def test_writer_does_not_overwrite(rec, tmp_path):
    p = write_gaitwatch_mat(rec, tmp_path / "x.mat")
    with pytest.raises(FileExistsError, match="overwrite"):
        write_gaitwatch_mat(rec, p)
    write_gaitwatch_mat(rec, p, overwrite=True)


def test_sd_dump_round_trip(rec, tmp_path):
    p = write_sd_dump(rec, tmp_path / "card.bin")
    assert p.stat().st_size % 512 == 0
    back = read_sd_dump(p)
    assert np.array_equal(back.counts, rec.counts)
    assert back.header.start == rec.header.start and back.header.file_number == 1340
    assert back.channel_names == rec.channel_names
    assert read_recording(p).n_samples == 777


def test_truncated_sd_dump(rec, tmp_path):
    p = write_sd_dump(rec, tmp_path / "card.bin")
    raw = p.read_bytes()
    (tmp_path / "cut.bin").write_bytes(raw[:-1024])
    with pytest.raises(FileFormatError, match="truncated"):
        read_sd_dump(tmp_path / "cut.bin")
    (tmp_path / "tiny.bin").write_bytes(raw[:100])
    with pytest.raises(FileFormatError, match="shorter than the 512-byte header"):
        read_sd_dump(tmp_path / "tiny.bin")


def test_not_a_gaitwatch_recording(tmp_path):
    p = tmp_path / "other.mat"
    scipy.io.savemat(p, {"Angles": np.zeros((3, 4))})
    with pytest.raises(FileFormatError, match=r"other\.mat.*not a GaitWatch recording.*Angles"):
        read_gaitwatch_mat(p)
    q = tmp_path / "junk.mat"
    q.write_bytes(b"hello world" * 30)
    with pytest.raises(FileFormatError, match="not a MATLAB"):
        read_gaitwatch_mat(q)


def _write_raw(path, data, **fields):
    fh = {"NChannels": np.uint16(23), "NSamples": np.uint32(data.size), "SampFreq": np.uint16(200)}
    fh.update(fields)
    scipy.io.savemat(path, {"data": data, "FileHeader": fh})


def test_header_disagreeing_with_data(tmp_path):
    data = np.zeros((10, 23), np.int16)
    _write_raw(tmp_path / "a.mat", data, NSamples=np.uint32(10))  # rows, not values: the classic mistake
    with pytest.raises(FileFormatError, match=r"NSamples is 10 values.*data has 10 rows"):
        read_gaitwatch_mat(tmp_path / "a.mat")
    _write_raw(tmp_path / "b.mat", data, NChannels=np.uint16(22))
    with pytest.raises(FileFormatError, match="NChannels says 22"):
        read_gaitwatch_mat(tmp_path / "b.mat")
    _write_raw(tmp_path / "c.mat", data, SampFreq=np.uint16(0))
    with pytest.raises(FileFormatError, match="SampFreq is 0"):
        read_gaitwatch_mat(tmp_path / "c.mat")


def test_counts_are_read_only(rec):
    with pytest.raises(ValueError):
        rec.counts[0, 0] = 1


def test_channel_numbers_are_one_based(rec):
    assert np.array_equal(rec.channel(1), rec.counts[:, 0])
    with pytest.raises(ValueError, match="channel=24"):
        rec.channel(24)


def test_magnetometer_demultiplexing():
    n = 3000
    t = np.arange(n) / 200
    truth = np.stack([400 * np.sin(t), 300 * np.cos(0.7 * t) - 100, 250 * np.sin(0.3 * t) + 50], axis=1)
    raw = multiplex_magnetometer(truth)
    (ix, vx), (iy, vy), (iz, vz) = split_magnetometer(raw)
    assert ix.size + iy.size + iz.size == n
    assert np.all(ix % 3 == 0) and np.all(iy % 3 == 1) and np.all(iz % 3 == 2)
    demux = demultiplex_magnetometer(raw)
    assert demux.shape == (n, 3)
    assert np.max(np.abs(demux[3:-3] - truth[3:-3])) < 1.0  # rounding plus spline error, counts


def test_invalid_magnetometer_values_are_dropped():
    raw = np.array([-19000, 5, 20005] * 10 + [32767, 32766], dtype=np.int16)
    (ix, _), (iy, _), (iz, _) = split_magnetometer(raw)
    assert ix.size == iy.size == iz.size == 10


def test_spike_removal():
    v = np.full(50, 100.0)
    v[20] = 5000.0
    out = remove_spikes(v, 1000.0)
    assert out[20] == pytest.approx(100.0) and np.all(out == 100.0)
    assert v[20] == 5000.0  # input untouched


def test_header_table(rec):
    table = header_table(rec)
    assert table.loc["SampFreq", "value"] == 200
    assert "777 rows" in table.loc["NSamples", "meaning"]


def test_counts_that_int16_cannot_hold_unaltered_are_refused(rec, tmp_path):
    data = rec.counts.astype(float)
    _write_raw(tmp_path / "whole.mat", data)  # whole numbers as doubles: read as they are
    assert np.array_equal(read_gaitwatch_mat(tmp_path / "whole.mat").counts, rec.counts)
    _write_raw(tmp_path / "units.mat", data / 1000.0)  # physical units: never cast to int16
    with pytest.raises(FileFormatError, match=r"units\.mat: data is float64 with .* fractional values"):
        read_gaitwatch_mat(tmp_path / "units.mat")
    _write_raw(tmp_path / "complex.mat", data + 1j)
    with pytest.raises(FileFormatError, match="data is complex"):
        read_gaitwatch_mat(tmp_path / "complex.mat")


@pytest.mark.parametrize("fs, words", [(np.nan, "SampFreq is nan"), (np.inf, "SampFreq is inf"),
                                       (1e-9, "SampFreq is 1e-09"), ("200", "SampFreq is text '200'"),
                                       (200.5, "SampFreq is 200.5")])
def test_sampling_rate_must_be_whole_hz(tmp_path, fs, words):
    _write_raw(tmp_path / "a.mat", np.zeros((10, 23), np.int16), SampFreq=fs)
    with pytest.raises(FileFormatError, match=words):
        read_gaitwatch_mat(tmp_path / "a.mat")


def test_other_channel_counts_are_not_gaitwatch(tmp_path):
    for n in (22, 24):
        _write_raw(tmp_path / "a.mat", np.zeros((10, n), np.int16), NChannels=np.uint16(n))
        with pytest.raises(FileFormatError, match=f"NChannels says {n} channels.*not a GaitWatch recording"):
            read_gaitwatch_mat(tmp_path / "a.mat")


def test_header_dates_are_checked(rec, tmp_path):
    bad = np.array([[0, 0, 8, 0, 10, 13, 14]], np.uint8)
    _write_raw(tmp_path / "a.mat", np.zeros((10, 23), np.int16), time_begin=bad)
    with pytest.raises(FileFormatError, match="time_begin is day 10, month 13, year 2014"):
        read_gaitwatch_mat(tmp_path / "a.mat")
    raw = bytearray(write_sd_dump(rec, tmp_path / "card.bin").read_bytes())
    raw[10] = 13  # time_begin's month
    (tmp_path / "card.bin").write_bytes(bytes(raw))
    with pytest.raises(FileFormatError, match="month 13"):
        read_sd_dump(tmp_path / "card.bin")
    _write_raw(tmp_path / "b.mat", np.zeros((10, 23), np.int16), time_begin=np.zeros((1, 7), np.uint8))
    assert read_gaitwatch_mat(tmp_path / "b.mat").header.start is None  # no date at all is allowed


def test_read_recording_refuses_what_is_no_recording(tmp_path):
    (tmp_path / "walk.tsv").write_text("NO_OF_FRAMES\t3\nFREQUENCY\t100\n")
    with pytest.raises(FileFormatError, match=r"walk\.tsv: not a GaitWatch recording.*QTM TSV export"):
        read_recording(tmp_path / "walk.tsv")
    (tmp_path / "noise.bin").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(FileFormatError, match="not a GaitWatch recording.*byte 5 is 4"):
        read_recording(tmp_path / "noise.bin")
    with pytest.raises(FileFormatError, match="is a directory, not a regular file"):
        read_recording(tmp_path)
    with pytest.raises(FileFormatError, match="character device"):
        read_recording("/dev/zero")
