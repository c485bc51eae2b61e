"""A corpus of malformed and unusual inputs, each with its expected outcome, run against the command line.

Every case builds its input in a temporary folder, by code, from the default
study's files (``data/default_study``) or from the real QTM exports (copied
first: the originals are read-only), and runs ``gaitwatch inspect``,
``calibrate``, ``simulate`` or ``study run`` on it: in-process through
:func:`gaitwatch_lib.cli.main` (with a time limit), or, for the inputs that
could block or exhaust memory and for a few others, as a separate process
with a time and memory limit, to see its exit status.

``expect="refused"``: the command exits non-zero, without a traceback, and
its message names the file (or the option) and says what is wrong (the
case's ``words``). ``expect="accepted"``: it exits 0 and the case's
``check`` confirms the result is right (nothing altered). :data:`CASES`
holds them all; :func:`test_the_corpus` checks its make-up, and
:func:`corpus_counts` gives the numbers.
"""

from __future__ import annotations

import io
import json
import os
import re
import resource
import shutil
import signal
import struct
import subprocess
import sys
from collections import Counter
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import scipy.io

from conftest import require_real
from gaitwatch_lib import cli
from gaitwatch_lib.device.profile import load_profile
from gaitwatch_lib.io.qualisys import read_markers
from gaitwatch_lib.io.recording import read_recording, write_sd_dump
from gaitwatch_lib.paths import REPO_ROOT, default_study_manifest
from gaitwatch_lib.study_manifest import load_study
from test_qualisys_io import build_c3d

STUDY_DIR = default_study_manifest().parent
GW = STUDY_DIR / "gaitwatch" / "GaitWatch_0102.mat"  # a trial recording: 5427 rows of 23 channels
GYRO = STUDY_DIR / "manoeuvres" / "calib_left_shank_gyro_y.mat"  # left shank gyroscope (channel 7), 5 turns
ACC = STUDY_DIR / "manoeuvres" / "calib_left_shank_acc.mat"  # left shank accelerometer positions
QMAT = STUDY_DIR / "qualisys" / "S01_jumping_1.mat"
QTSV = STUDY_DIR / "qualisys" / "S01_normal_gait_1.tsv"
PROFILE = REPO_ROOT / "gaitwatch_lib" / "profiles" / "gaitwatch_2013-12-10.toml"
TSV14, TSV26, C3D = ("qtm/qtm2014_two_markers_120hz.tsv", "qtm/qtm2026_sit_to_stand_100hz.tsv",
                     "qtm/qtm_2_17_55_markers_200hz.c3d")
TIMEOUT_S = 30  # in-process: a case taking longer is a hang
SUBPROCESS_TIMEOUT_S = 90  # a separate process (imports included, on a shared machine)
MEMORY_LIMIT_BYTES = 3 * 1024 ** 3  # address space of a separate process: a read of /dev/zero stops here


@dataclass
class Ctx:
    """What a case's ``make`` gets: its folder and the real-data helper; ``named`` is set by ``make``."""

    tmp: Path
    named: str = ""  # the file (or option) the message must name


@dataclass(frozen=True)
class Case:
    name: str
    command: str  # "inspect", "calibrate", "simulate", "study run"
    expect: str  # "refused" or "accepted"
    make: Callable  # make(ctx) -> argv of gaitwatch; sets ctx.named
    words: tuple = ()  # refused: what the message says is wrong
    check: Callable | None = None  # accepted: check(ctx, stdout), asserting the result is right
    subprocess: bool = False
    real: bool = False  # built from ../shared/data/real


CASES: list[Case] = []


def refuse(command, name, make, *words, subprocess=False, real=False):
    CASES.append(Case(name, command, "refused", make, tuple(words), None, subprocess, real))


def accept(command, name, make, check, real=False):
    CASES.append(Case(name, command, "accepted", make, (), check, False, real))


def corpus_counts() -> dict:
    """How many cases there are, by expected outcome and by command."""
    return {"cases": len(CASES), **Counter(c.expect for c in CASES),
            **{f"command {k}": v for k, v in Counter(c.command for c in CASES).items()}}


# ---------------------------------------------------------------------------------------------
# building inputs
# ---------------------------------------------------------------------------------------------

def real(relative: str) -> Path:
    return require_real(relative)


def copy_in(ctx: Ctx, src: Path, name: str | None = None) -> Path:
    p = ctx.tmp / (name or src.name)
    shutil.copyfile(src, p)
    os.chmod(p, 0o644)
    return p


def edited(ctx: Ctx, src: Path, edit, name: str | None = None) -> Path:
    """``src`` copied into the case's folder with ``edit(bytes) -> bytes`` applied (it must change them)."""
    raw = src.read_bytes()
    new = edit(raw)
    assert new != raw, "the edit changed nothing"
    p = ctx.tmp / (name or src.name)
    p.write_bytes(new)
    return p


def text_edit(fn):
    """An edit of UTF-8 text, as bytes -> bytes."""
    return lambda raw: fn(raw.decode("utf-8")).encode("utf-8")


def header_value(key: str, value: str):
    """Replace the value of a QTM TSV header line."""
    return text_edit(lambda t: re.sub(rf"(?m)^{key}\t[^\r\n]*", f"{key}\t{value}", t, count=1))


def data_cell(row: int, col: int, value: str):
    """Replace cell ``col`` (0-based) of data row ``row`` (0-based) of a QTM TSV with a column line."""
    def fn(t: str) -> str:
        lines = t.split("\r\n")
        first = next(i for i, ln in enumerate(lines) if ln.startswith("Frame\t")) + 1
        cells = lines[first + row].split("\t")
        cells[col] = value
        lines[first + row] = "\t".join(cells)
        return "\r\n".join(lines)
    return text_edit(fn)


@lru_cache(maxsize=None)
def _gw_source(src: Path):
    mat = scipy.io.loadmat(src, squeeze_me=False, struct_as_record=True)
    fh = mat["FileHeader"][0, 0]
    return mat["data"], {n: fh[n] for n in fh.dtype.names}


def gw_mat(ctx: Ctx, name="rec.mat", src=GW, data=None, drop=(), **fields) -> Path:
    """A GaitWatch .mat like ``src`` with ``data`` (array or function of the original) and header fields."""
    d, h = _gw_source(src)
    d, h = d.copy(), dict(h)
    d = data(d) if callable(data) else (d if data is None else data)
    for k in drop:
        h.pop(k)
    h.update(fields)
    p = ctx.tmp / name
    scipy.io.savemat(p, {"data": d, "FileHeader": h})
    return p


def gw_without(ctx: Ctx, variable: str) -> Path:
    d, h = _gw_source(GW)
    p = ctx.tmp / "rec.mat"
    scipy.io.savemat(p, {k: v for k, v in {"data": d, "FileHeader": h}.items() if k != variable})
    return p


SD = {"NChannels": 4, "time_begin": 5, "NSamples": 19, "prefix": 33, "SampFreq": 47, "names": 62}


def sd_dump(ctx: Ctx, edits=(), cut=None, name="card.bin", src=GW) -> Path:
    """``src`` written as an SD-card dump, with ``(offset, bytes)`` edits, cut to ``cut`` bytes."""
    p = write_sd_dump(read_recording(src), ctx.tmp / name)
    raw = bytearray(p.read_bytes())
    for off, b in edits:
        raw[off:off + len(b)] = b
    p.write_bytes(bytes(raw[:cut] if cut is not None else raw))
    return p


def qtm_mat(ctx: Ctx, edit, name="capture.mat") -> Path:
    """The default study's QTM MAT export with ``edit(top, labeled)`` applied to its struct."""
    mat = scipy.io.loadmat(QMAT, squeeze_me=False, struct_as_record=True)
    var = [k for k in mat if not k.startswith("__")][0]
    top = mat[var]
    lab = top[0, 0]["Trajectories"][0, 0]["Labeled"]
    out = edit(top, lab)
    p = ctx.tmp / name
    scipy.io.savemat(p, out if isinstance(out, dict) else {var: top})
    return p


def c3d_params(raw: bytes) -> dict:
    """``'GROUP:NAME'`` -> offsets of an Intel C3D's parameters (entry, 'next' word, data) and its type."""
    off = (raw[0] - 1) * 512 + 4
    groups, params = {}, {}
    while True:
        nlen, gid = abs(struct.unpack_from("b", raw, off)[0]), struct.unpack_from("b", raw, off + 1)[0]
        if nlen == 0:
            break
        name = raw[off + 2:off + 2 + nlen].decode("latin-1")
        p = off + 2 + nlen
        nxt = struct.unpack_from("<h", raw, p)[0]
        if gid < 0:
            groups[-gid] = name
        else:
            body = p + 2
            ndim = raw[body + 1]
            params[(gid, name)] = dict(entry=off, next=p, dtype=struct.unpack_from("b", raw, body)[0],
                                       dims=list(raw[body + 2:body + 2 + ndim]), data=body + 2 + ndim)
        if nxt == 0:
            break
        off = p + nxt
    return {f"{groups[g]}:{n}": v for (g, n), v in params.items()}


def c3d_float(key: str, value: float):
    """Set a float parameter of an Intel C3D (and its header word, for POINT:RATE / POINT:SCALE if asked)."""
    def fn(raw: bytes) -> bytes:
        r = bytearray(raw)
        struct.pack_into("<f", r, c3d_params(raw)[key]["data"], value)
        return bytes(r)
    return fn


def c3d_header_float(offset: int, value: float):
    def fn(raw: bytes) -> bytes:
        r = bytearray(raw)
        struct.pack_into("<f", r, offset, value)
        return bytes(r)
    return fn


def chain(*edits):
    def fn(raw):
        for e in edits:
            raw = e(raw)
        return raw
    return fn


def c3d_byte(offset_fn, value: int):
    def fn(raw: bytes) -> bytes:
        r = bytearray(raw)
        r[offset_fn(raw)] = value
        return bytes(r)
    return fn


def c3d_next(key: str, value_fn):
    """Set the 'next' pointer of a parameter (``value_fn(entry) -> int``)."""
    def fn(raw: bytes) -> bytes:
        e = c3d_params(raw)[key]
        r = bytearray(raw)
        struct.pack_into("<h", r, e["next"], value_fn(e))
        return bytes(r)
    return fn


def c3d_frame_layout(raw: bytes):
    """(data start byte, frames, values per frame, points) of an Intel float C3D."""
    prm = c3d_params(raw)
    used = struct.unpack_from("<h", raw, prm["POINT:USED"]["data"])[0]
    start = 512 * (struct.unpack_from("<H", raw, 16)[0] - 1)
    first, last = struct.unpack_from("<HH", raw, 6)
    per_frame = 4 * used + struct.unpack_from("<H", raw, 4)[0]
    return start, last - first + 1, per_frame, used


def c3d_point_word(point: int, frame: int, word: int, value: float):
    """Set X/Y/Z/residual (``word`` 0..3) of a point at a frame of an Intel float C3D."""
    def fn(raw: bytes) -> bytes:
        start, _, per_frame, _ = c3d_frame_layout(raw)
        r = bytearray(raw)
        struct.pack_into("<f", r, start + 4 * (frame * per_frame + 4 * point + word), value)
        return bytes(r)
    return fn


def c3d_label(index: int, text: bytes):
    def fn(raw: bytes) -> bytes:
        e = c3d_params(raw)["POINT:LABELS"]
        width = e["dims"][0]
        r = bytearray(raw)
        r[e["data"] + index * width:e["data"] + (index + 1) * width] = text.ljust(width)
        return bytes(r)
    return fn


def _ieee_to_dec(b: bytes) -> bytes:
    """Little-endian IEEE floats as DEC (VAX F) floats: times 4, 16-bit words swapped."""
    f = (np.frombuffer(b, dtype="<f4") * np.float32(4.0)).astype("<f4")
    return f.view("<u2").reshape(-1, 2)[:, ::-1].astype("<u2").tobytes()


def c3d_to_dec(raw: bytes) -> bytes:
    """An Intel float C3D rewritten as a DEC one: every float (header, parameters, data), processor 85."""
    r = bytearray(raw)
    for off in (12, 20):
        r[off:off + 4] = _ieee_to_dec(raw[off:off + 4])
    for e in c3d_params(raw).values():
        if e["dtype"] == 4:
            n = int(np.prod(e["dims"])) if e["dims"] else 1
            r[e["data"]:e["data"] + 4 * n] = _ieee_to_dec(raw[e["data"]:e["data"] + 4 * n])
    start, n_frames, per_frame, _ = c3d_frame_layout(raw)
    end = start + 4 * n_frames * per_frame
    r[start:end] = _ieee_to_dec(raw[start:end])
    r[512 * (raw[0] - 1) + 3] = 85
    return bytes(r)


def processor_byte(raw: bytes) -> int:
    return 512 * (raw[0] - 1) + 3


def synthetic_big_endian_c3d(ctx: Ctx, name="be.c3d") -> Path:
    """The first 5 markers and 40 frames of the real C3D, written as a MIPS/SGI (big-endian) C3D."""
    m = read_markers(real(C3D))
    p = ctx.tmp / name
    build_c3d(p, np.round(m.positions_mm[:5, :40], 2), list(m.labels[:5]), 200.0, -0.1, proc=86)
    return p


def one_trial_manifest(ctx: Ctx, edit=None, profile: Path | None = None, name="study.toml") -> Path:
    """A study of the default study's normal-gait trial (absolute paths; its files are only read)."""
    t = load_study(default_study_manifest()).trial("S01_normal_gait_1")
    text = (f'format = "gaitwatch-study"\nformat_version = 1\nname = "one trial"\n'
            f'device_profile = "{profile if profile else "default"}"\n\n'
            f'[[subjects]]\nid = "S01"\nheight_m = 1.7\n\n'
            f'[[trials]]\nid = "{t.id}"\nsubject = "S01"\nexperiment = "normal_gait"\n'
            f'gaitwatch = "{t.gaitwatch}"\nqualisys = "{t.qualisys}"\n')
    if edit is not None:
        new = edit(text)
        assert new != text, "the edit changed nothing"
        text = new
    p = ctx.tmp / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


def profile_file(ctx: Ctx, edit) -> Path:
    text = PROFILE.read_text()
    new = edit(text)
    assert new != text
    p = ctx.tmp / "device.toml"
    p.write_text(new)
    return p


# ---------------------------------------------------------------------------------------------
# argv makers
# ---------------------------------------------------------------------------------------------

def inspect_(build, json_out=True):
    def make(ctx):
        p = build(ctx)
        ctx.named = str(p)
        return ["inspect", str(p)] + (["--json"] if json_out else [])
    return make


def calibrate_(build, *args, kind="gyro", named=None):
    def make(ctx):
        p = build(ctx)
        ctx.named = named or str(p)
        extra = list(args) if args else (["--channel", "7"] if kind in ("gyro", "acc2") else [])
        return ["calibrate", kind, str(p), *[a.format(tmp=ctx.tmp) for a in extra]]
    return make


def study_(build, *args, named=None):
    def make(ctx):
        p = build(ctx)
        ctx.named = named(ctx) if callable(named) else (named or str(p))
        return ["study", "run", str(p), "--out", str(ctx.tmp / "out"), *args]
    return make


def simulate_(build, *args, named=None):
    def make(ctx):
        p = build(ctx)
        ctx.named = named or str(p)
        return ["simulate", str(p), *args]
    return make


def special(path: str):
    return lambda ctx: Path(path)


def fifo(ctx: Ctx) -> Path:
    p = ctx.tmp / "pipe.mat"
    os.mkfifo(p)
    return p


def folder(ctx: Ctx) -> Path:
    p = ctx.tmp / "recording.mat"
    p.mkdir()
    return p


# ---------------------------------------------------------------------------------------------
# checks of accepted inputs: the result is what the unaltered input gives
# ---------------------------------------------------------------------------------------------

def same_markers_as(src_fn, labels=None):
    def check(ctx, out):
        info = json.loads(out)
        ref = read_markers(src_fn())
        got = read_markers(Path(info["path"]))
        assert info["n_frames"] == ref.n_frames and info["rate_hz"] == ref.rate_hz
        assert list(got.labels) == (labels or list(ref.labels))
        np.testing.assert_array_equal(got.positions_mm, ref.positions_mm)
    return check


def same_recording_as(src):
    def check(ctx, out):
        info = json.loads(out)
        ref, got = read_recording(src), read_recording(Path(info["path"]))
        assert got.counts.dtype == np.int16
        np.testing.assert_array_equal(got.counts, ref.counts)
        assert info["rate_hz"] == ref.fs_hz and info["n_frames"] == ref.n_samples
    return check


def gyro_result_is_true(ctx, out):
    res = json.loads(out)
    true = load_profile(STUDY_DIR / "truth" / "device_true.toml").gyro["left_shank"]["y"]
    assert res["scale"] == pytest.approx(true.k, rel=0.005) and len(res["turns"]) >= 5


# =============================================================================================
# inspect: GaitWatch .mat files
# =============================================================================================

for label, value, words in [
    ("NaN", np.nan, ("SampFreq is nan",)), ("inf", np.inf, ("SampFreq is inf",)),
    ("1e-9", 1e-9, ("SampFreq is 1e-09",)), ("text", "200", ("SampFreq is text '200'",)),
    ("0", np.uint16(0), ("SampFreq is 0",)), ("negative", -200.0, ("SampFreq is -200",)),
    ("fractional", 200.5, ("SampFreq is 200.5", "whole Hz")), ("1e9", 1e9, ("SampFreq is 1000000000",)),
    ("a struct", {"hz": 200.0}, ("SampFreq is of type",)), ("complex", 200 + 1j, ("SampFreq is complex",)),
    ("empty", np.zeros((0, 0)), ("SampFreq has 0 values",)), ("two values", np.array([200.0, 200.0]),
                                                               ("SampFreq has 2 values",)),
]:
    refuse("inspect", f"gaitwatch SampFreq {label}",
           inspect_(lambda ctx, v=value: gw_mat(ctx, SampFreq=v)), *words)

refuse("inspect", "gaitwatch 22 channels", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: d[:, :22], NChannels=np.uint16(22), NSamples=np.uint32(5427 * 22),
    ChannelNames=np.array(["ch"] * 22))), "NChannels says 22", "not a GaitWatch recording", "23 channels")
refuse("inspect", "gaitwatch 24 channels", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: np.hstack([d, d[:, :1]]), NChannels=np.uint16(24), NSamples=np.uint32(5427 * 24),
    ChannelNames=np.array(["ch"] * 24))), "NChannels says 24", "not a GaitWatch recording")
refuse("inspect", "gaitwatch data 22 columns, header 23", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: d[:, :22])), "data has shape (5427, 22)", "NChannels says 23")
refuse("inspect", "gaitwatch NChannels 23.5", inspect_(lambda ctx: gw_mat(ctx, NChannels=23.5)),
       "NChannels is 23.5")
refuse("inspect", "gaitwatch NSamples counts rows", inspect_(lambda ctx: gw_mat(ctx, NSamples=np.uint32(5427))),
       "NSamples is 5427 values")
refuse("inspect", "gaitwatch NSamples NaN", inspect_(lambda ctx: gw_mat(ctx, NSamples=np.nan)), "NSamples is nan")
refuse("inspect", "gaitwatch data in physical units", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: d.astype(float) / 1000.0)), "fractional values", "physical units")
refuse("inspect", "gaitwatch data one fractional value", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: np.where(np.arange(d.size).reshape(d.shape) == 1000, d + 0.5, d.astype(float)))),
    "1 fractional values", "row 44, channel 12")
refuse("inspect", "gaitwatch data complex", inspect_(lambda ctx: gw_mat(ctx, data=lambda d: d + 1j)),
       "data is complex")
refuse("inspect", "gaitwatch data NaN", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: np.where(np.arange(d.size).reshape(d.shape) == 7, np.nan, d))), "non-finite values")
refuse("inspect", "gaitwatch data inf", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: np.where(np.arange(d.size).reshape(d.shape) == 7, np.inf, d))), "non-finite values")
refuse("inspect", "gaitwatch data beyond int16", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: d.astype(np.int32) + 40000)), "outside int16")
refuse("inspect", "gaitwatch data a cell array", inspect_(lambda ctx: gw_mat(
    ctx, data=np.array([[np.zeros(3), np.ones(2)]] * 23, dtype=object).T, NSamples=np.uint32(46))),
    "data is a cell")
refuse("inspect", "gaitwatch data text", inspect_(lambda ctx: gw_mat(ctx, data=np.array(["a" * 23] * 3))),
       "data has shape")
refuse("inspect", "gaitwatch time_begin month 13", inspect_(lambda ctx: gw_mat(
    ctx, time_begin=np.array([[0, 6, 10, 0, 10, 13, 13]], np.uint8))), "time_begin", "month 13",
    "month must be in 1..12")
refuse("inspect", "gaitwatch time_begin day 32", inspect_(lambda ctx: gw_mat(
    ctx, time_begin=np.array([[0, 6, 10, 0, 32, 12, 13]], np.uint8))), "time_begin is day 32")
refuse("inspect", "gaitwatch time_end hour 25", inspect_(lambda ctx: gw_mat(
    ctx, time_end=np.array([[0, 6, 25, 0, 10, 12, 13]], np.uint8))), "time_end", "25:06:00")
refuse("inspect", "gaitwatch half a date", inspect_(lambda ctx: gw_mat(
    ctx, time_begin=np.array([[0, 6, 10, 0, 0, 12, 13]], np.uint8))), "time_begin is day 0, month 12")
refuse("inspect", "gaitwatch time_begin 6 bytes", inspect_(lambda ctx: gw_mat(
    ctx, time_begin=np.array([[0, 6, 10, 0, 10, 12]], np.uint8))), "time_begin has 6 bytes")
refuse("inspect", "gaitwatch time_begin not bytes", inspect_(lambda ctx: gw_mat(
    ctx, time_begin=np.array([[0, 6, 10, 0, 300, 12, 13]], float))), "time_begin is", "0..255")
refuse("inspect", "gaitwatch FileNumber negative", inspect_(lambda ctx: gw_mat(ctx, FileNumber=-1.0)),
       "FileNumber is -1", "0..65535")
refuse("inspect", "gaitwatch RecMode beyond uint8", inspect_(lambda ctx: gw_mat(ctx, RecMode=300.0)),
       "RecMode is 300", "0..255")
refuse("inspect", "gaitwatch ChannelNames 22", inspect_(lambda ctx: gw_mat(
    ctx, ChannelNames=np.array(["ch%02d" % k for k in range(22)]))), "ChannelNames has 22 names")
refuse("inspect", "gaitwatch Mag_set fractional", inspect_(lambda ctx: gw_mat(
    ctx, Mag_set=np.array([[1.5, 0, 0, 0]]))), "Mag_set is [1.5")
refuse("inspect", "gaitwatch no FileHeader", inspect_(lambda ctx: gw_without(ctx, "FileHeader")),
       "not a GaitWatch recording: no variable FileHeader")
refuse("inspect", "gaitwatch no data", inspect_(lambda ctx: gw_without(ctx, "data")), "no variable data")
refuse("inspect", "gaitwatch FileHeader without SampFreq", inspect_(lambda ctx: gw_mat(ctx, drop=("SampFreq",))),
       "FileHeader lacks", "SampFreq")
refuse("inspect", "gaitwatch truncated", inspect_(lambda ctx: edited(ctx, GW, lambda b: b[:len(b) // 2])),
       "MAT")
refuse("inspect", "gaitwatch MATLAB header then garbage", inspect_(lambda ctx: edited(
    ctx, GW, lambda b: b[:128] + bytes(range(256)) * 40)), "MAT")
refuse("inspect", "empty .mat file", inspect_(lambda ctx: edited(ctx, GW, lambda b: b"")), "unsupported file")

accept("inspect", "gaitwatch data as whole doubles", inspect_(lambda ctx: gw_mat(
    ctx, data=lambda d: d.astype(float))), same_recording_as(GW))
accept("inspect", "gaitwatch data as int32", inspect_(lambda ctx: gw_mat(ctx, data=lambda d: d.astype(np.int32))),
       same_recording_as(GW))
accept("inspect", "gaitwatch SampFreq as a double", inspect_(lambda ctx: gw_mat(ctx, SampFreq=200.0)),
       same_recording_as(GW))
accept("inspect", "gaitwatch without a date", inspect_(lambda ctx: gw_mat(
    ctx, time_begin=np.zeros((1, 7), np.uint8), time_end=np.zeros((1, 7), np.uint8))),
    lambda ctx, out: (json.loads(out)["start"] is None) or pytest.fail("a start without a date"))
accept("inspect", "gaitwatch without any samples", inspect_(lambda ctx: gw_mat(
    ctx, data=np.zeros((0, 23), np.int16), NSamples=np.uint32(0))),
    lambda ctx, out: json.loads(out)["n_frames"] == 0 or pytest.fail("rows"))
accept("inspect", "gaitwatch SD-card dump", inspect_(lambda ctx: sd_dump(ctx)),
       lambda ctx, out: (json.loads(out)["kind"] == "gaitwatch-sd" and json.loads(out)["n_frames"] == 5427)
       or pytest.fail(out))

# ---- SD-card dumps ---------------------------------------------------------------------------
refuse("inspect", "SD dump 22 channels", inspect_(lambda ctx: sd_dump(ctx, [(SD["NChannels"], b"\x16")])),
       "NChannels is 22", "not a GaitWatch SD dump")
refuse("inspect", "SD dump 24 channels", inspect_(lambda ctx: sd_dump(ctx, [(SD["NChannels"], b"\x18")])),
       "NChannels is 24")
refuse("inspect", "SD dump SampFreq 0", inspect_(lambda ctx: sd_dump(ctx, [(SD["SampFreq"], b"\x00\x00")])),
       "SampFreq is 0")
refuse("inspect", "SD dump truncated", inspect_(lambda ctx: sd_dump(ctx, cut=512 * 20)), "truncated")
refuse("inspect", "SD dump month 13", inspect_(lambda ctx: sd_dump(ctx, [(SD["time_begin"] + 5, b"\x0d")])),
       "time_begin", "month 13")
refuse("inspect", "SD dump non-ASCII channel name", inspect_(lambda ctx: sd_dump(
    ctx, [(SD["names"] + 3, b"\xe9")])), "ChannelNames[0]", "0xe9", "not ASCII")

# =============================================================================================
# inspect: QTM TSV exports
# =============================================================================================

R14, R26 = (lambda: real(TSV14)), (lambda: real(TSV26))


def tsv(src_fn, edit, name=None):
    return lambda ctx: edited(ctx, src_fn(), edit, name)


for label, value, words in [
    ("contradicting Time (12 Hz)", "12", ("FREQUENCY contradicts the Time column", "implies 120 Hz")),
    ("contradicting Time (1200 Hz)", "1200", ("FREQUENCY contradicts the Time column",)),
    ("NaN", "nan", ("FREQUENCY is nan",)), ("inf", "inf", ("FREQUENCY is inf",)),
    ("1e-9", "1e-9", ("FREQUENCY is 1e-09",)), ("EXT", "EXT", ("FREQUENCY is 'EXT'",)),
    ("0", "0", ("FREQUENCY is 0",)), ("negative", "-120", ("FREQUENCY is -120",)),
]:
    refuse("inspect", f"tsv FREQUENCY {label}", inspect_(tsv(R14, header_value("FREQUENCY", value))), *words,
           real=True)

refuse("inspect", "tsv FREQUENCY contradicting Time (new layout)", inspect_(tsv(
    R26, header_value("FREQUENCY", "10"))), "FREQUENCY contradicts the Time column", real=True)
refuse("inspect", "tsv no FREQUENCY", inspect_(tsv(R14, text_edit(lambda t: t.replace("FREQUENCY\t120\r\n", "")))),
       "no FREQUENCY", real=True)
refuse("inspect", "tsv duplicate labels", inspect_(tsv(R14, text_edit(lambda t: t.replace("right_ankle", "RIGHT_KNEE")))),
       "label 'RIGHT_KNEE' is given to markers 1 and 2", real=True)
refuse("inspect", "tsv duplicate labels (new layout)", inspect_(tsv(R26, text_edit(
    lambda t: t.replace("New 0002", "New 0000")))), "label 'New 0000'", "unique", real=True)
refuse("inspect", "tsv empty label", inspect_(tsv(R14, text_edit(lambda t: t.replace(
    "MARKER_NAMES\tRIGHT_KNEE\tright_ankle", "MARKER_NAMES\t \tright_ankle")))), "marker 1 has an empty label",
    real=True)
refuse("inspect", "tsv MARKER_NAMES empty", inspect_(tsv(R14, text_edit(lambda t: t.replace(
    "MARKER_NAMES\tRIGHT_KNEE\tright_ankle", "MARKER_NAMES")))), "MARKER_NAMES lists no marker", real=True)
refuse("inspect", "tsv NO_OF_MARKERS wrong", inspect_(tsv(R14, header_value("NO_OF_MARKERS", "3"))),
       "NO_OF_MARKERS is 3", real=True)
refuse("inspect", "tsv NO_OF_FRAMES wrong", inspect_(tsv(R14, header_value("NO_OF_FRAMES", "7200"))),
       "NO_OF_FRAMES is 7200 but the file has 720 data rows", real=True)
refuse("inspect", "tsv NO_OF_FRAMES text", inspect_(tsv(R14, header_value("NO_OF_FRAMES", "many"))),
       "NO_OF_FRAMES is 'many'; expected an integer", real=True)
for label, value, words in [
    ("overflowing coordinate", "1e400", ("'1e400' is not a finite number",)),
    ("infinite coordinate", "inf", ("'inf' is not a finite number",)),
    ("coordinate 'nan'", "nan", ("'nan' is not a finite number",)),
    ("coordinate text", "abc", ("'abc' is not a number",)),
    ("decimal comma", "1440,857", ("'1440,857' is not a number",)),
    ("Time NaN", "", ("Time",)),
]:
    col = 1 if label.startswith("Time") else 2
    refuse("inspect", f"tsv {label}", inspect_(tsv(R14, data_cell(100, col, value))), *words, "line 112", real=True)
refuse("inspect", "tsv row missing a column", inspect_(tsv(R14, text_edit(
    lambda t: t.replace("\t474.694\t", "\t", 1)))), "line 12: 7 columns; expected 8", real=True)
refuse("inspect", "tsv row with an extra column", inspect_(tsv(R14, text_edit(
    lambda t: t.replace("\t474.694\t", "\t474.694\t1.0\t", 1)))), "line 12: 9 columns", real=True)
refuse("inspect", "tsv mixed encodings", inspect_(tsv(R26, lambda b: b.replace(
    b"New 0000", "Knöchel".encode("utf-8"), 1).replace(b"New 0002", b"Kn\xf6chel2", 1))),
    "line 10", "0xf6 is not UTF-8", "mixed encodings", real=True)
refuse("inspect", "tsv UTF-16", inspect_(tsv(R14, lambda b: b.decode("utf-8").encode("utf-16"))), "UTF-16",
       real=True)
refuse("inspect", "tsv NUL byte", inspect_(tsv(R14, lambda b: b[:5000] + b"\x00" + b[5000:])), "NUL byte",
       real=True)
refuse("inspect", "tsv 6D export", inspect_(tsv(R14, header_value("DATA_INCLUDED", "6D"))),
       "DATA_INCLUDED is '6D'", real=True)
refuse("inspect", "tsv dropped row", inspect_(tsv(R14, text_edit(lambda t: re.sub(r"\r\n5\t[^\r]*", "", t, 1)))),
       "NO_OF_FRAMES is 720 but the file has 719", real=True)
refuse("inspect", "tsv dropped row, frame count fixed", inspect_(tsv(R14, chain(text_edit(
    lambda t: re.sub(r"\r\n5\t[^\r]*", "", t, 1)), header_value("NO_OF_FRAMES", "719")))),
    "Frame is 6; expected 5", real=True)
refuse("inspect", "tsv Frame fractional", inspect_(tsv(R14, data_cell(3, 0, "4.5"))), "Frame is 4.5", real=True)
refuse("inspect", "tsv Time jumps", inspect_(tsv(R14, data_cell(50, 1, "0.5"))), "line 62",
       "FREQUENCY contradicts the Time column", real=True)
refuse("inspect", "tsv cut mid-row", inspect_(tsv(R14, lambda b: b[:-40])), "columns", real=True)
refuse("inspect", "tsv without any header", inspect_(lambda ctx: edited(
    ctx, real(TSV14), lambda b: b"\r\n".join(b.split(b"\r\n")[11:]))), "without a QTM header line", real=True)
refuse("inspect", "tsv empty", inspect_(lambda ctx: edited(ctx, real(TSV14), lambda b: b"")),
       "without a QTM header line", real=True)
refuse("inspect", "tsv header only, no MARKER_NAMES", inspect_(lambda ctx: edited(
    ctx, real(TSV14), lambda b: b"\r\n".join(b.split(b"\r\n")[:8]))), "no MARKER_NAMES", real=True)
refuse("inspect", "tsv default study FREQUENCY contradicting Time", inspect_(tsv(
    lambda: QTSV, header_value("FREQUENCY", "1000"))), "FREQUENCY contradicts the Time column")

accept("inspect", "tsv UTF-8 byte-order mark", inspect_(tsv(R14, lambda b: b"\xef\xbb\xbf" + b)),
       same_markers_as(R14), real=True)
accept("inspect", "tsv UTF-8 byte-order mark (new layout)", inspect_(tsv(R26, lambda b: b"\xef\xbb\xbf" + b)),
       same_markers_as(R26), real=True)
accept("inspect", "tsv LF line ends", inspect_(tsv(R14, lambda b: b.replace(b"\r\n", b"\n"))),
       same_markers_as(R14), real=True)
accept("inspect", "tsv trailing blank lines", inspect_(tsv(R14, lambda b: b + b"\r\n\r\n")), same_markers_as(R14),
       real=True)
accept("inspect", "tsv Latin-1 label", inspect_(tsv(R14, lambda b: b.replace(b"right_ankle", b"Kn\xf6chel"))),
       same_markers_as(R14, ["RIGHT_KNEE", "Knöchel"]), real=True)
accept("inspect", "tsv UTF-8 label", inspect_(tsv(R14, lambda b: b.replace(b"right_ankle", "Knöchel_膝".encode()))),
       same_markers_as(R14, ["RIGHT_KNEE", "Knöchel_膝"]), real=True)
accept("inspect", "tsv without the column line", inspect_(tsv(R14, lambda b: b"\r\n".join(
    ln for ln in b.split(b"\r\n") if not ln.startswith(b"Frame\t")))), same_markers_as(R14), real=True)
accept("inspect", "tsv named .txt", inspect_(lambda ctx: copy_in(ctx, real(TSV26), "export.txt")),
       same_markers_as(R26), real=True)
accept("inspect", "tsv of the default study", inspect_(lambda ctx: copy_in(ctx, QTSV)), same_markers_as(lambda: QTSV))


def _gap_check(ctx, out):
    m = read_markers(Path(json.loads(out)["path"]))
    assert np.isnan(m.marker("RIGHT_KNEE")[100]).all() and not np.isnan(m.marker("right_ankle")[100]).any()
    assert np.isnan(m.positions_mm).sum() == 3


accept("inspect", "tsv missing marker as empty cells", inspect_(tsv(R14, chain(
    data_cell(100, 2, ""), data_cell(100, 3, ""), data_cell(100, 4, "")))), _gap_check, real=True)

# =============================================================================================
# inspect: C3D
# =============================================================================================

RC3D = lambda: real(C3D)  # noqa: E731


def c3d(edit, name=None):
    return lambda ctx: edited(ctx, real(C3D), edit, name)


refuse("inspect", "c3d parameter pointer loops onto itself", inspect_(c3d(c3d_next(
    "POINT:RATE", lambda e: -(e["next"] - e["entry"])))), "'next' pointer", "points backwards", "loop",
    subprocess=True, real=True)
refuse("inspect", "c3d parameter pointer loops (in-process)", inspect_(c3d(c3d_next(
    "POINT:USED", lambda e: -(e["next"] - e["entry"])))), "'next' pointer", "loop", real=True)
refuse("inspect", "c3d parameter pointer backwards", inspect_(c3d(c3d_next("POINT:LABELS", lambda e: -200))),
       "points backwards", real=True)
refuse("inspect", "c3d Intel file read as DEC", inspect_(c3d(c3d_byte(processor_byte, 85))), "POINT:RATE is",
       real=True)
refuse("inspect", "c3d Intel file read as MIPS", inspect_(c3d(c3d_byte(processor_byte, 86))), "processor type 86",
       real=True)
refuse("inspect", "c3d DEC file read as Intel", inspect_(c3d(chain(c3d_to_dec, c3d_byte(processor_byte, 84)))),
       "POINT:RATE is", "number format", "processor type 84", real=True)
refuse("inspect", "c3d MIPS file read as Intel", inspect_(lambda ctx: edited(
    ctx, synthetic_big_endian_c3d(ctx, "src.c3d"), c3d_byte(processor_byte, 84), "be.c3d")), "processor type 84",
    real=True)
refuse("inspect", "c3d unknown processor", inspect_(c3d(c3d_byte(processor_byte, 90))), "processor type 90",
       real=True)
refuse("inspect", "c3d no 0x50 signature", inspect_(c3d(c3d_byte(lambda r: 1, 0x51), "capture.c3d")),
       "not a C3D file", real=True)
refuse("inspect", "c3d float data read as integers", inspect_(c3d(chain(
    c3d_float("POINT:SCALE", 0.07623225), c3d_header_float(12, 0.07623225)))), "beyond the 340 frames",
    "POINT:SCALE's sign", real=True)
refuse("inspect", "c3d POINT:SCALE sign disagreeing with the header", inspect_(c3d(c3d_float(
    "POINT:SCALE", 0.07623225))), "POINT:SCALE is 0.0762", "header word 7-8", real=True)
for label, value in [("NaN", np.nan), ("inf", np.inf), ("1e-9", 1e-9), ("0", 0.0), ("negative", -200.0)]:
    refuse("inspect", f"c3d POINT:RATE {label}", inspect_(c3d(c3d_float("POINT:RATE", value))), "POINT:RATE is",
           real=True)
refuse("inspect", "c3d header rate disagreeing", inspect_(c3d(c3d_header_float(20, 100.0))),
       "POINT:RATE is 200 Hz but header word 11-12 says 100 Hz", real=True)
refuse("inspect", "c3d duplicate labels", inspect_(c3d(c3d_label(1, b"L_IAS"))), "POINT:LABELS",
       "label 'L_IAS' is given to markers 1 and 2", real=True)
refuse("inspect", "c3d empty label", inspect_(c3d(c3d_label(3, b""))), "marker 4 has an empty label", real=True)
refuse("inspect", "c3d infinite coordinate", inspect_(c3d(c3d_point_word(2, 10, 1, np.inf))),
       "marker 'R_IPS' has Y = inf at frame 715", real=True)
refuse("inspect", "c3d fractional residual word", inspect_(c3d(c3d_point_word(0, 0, 3, 7.25))),
       "residual word of point 'L_IAS'", "not a whole number", real=True)
refuse("inspect", "c3d NaN residual word", inspect_(c3d(c3d_point_word(0, 0, 3, np.nan))),
       "residual word of point 'L_IAS'", real=True)
refuse("inspect", "c3d truncated", inspect_(c3d(lambda b: b[:len(b) // 2])), "truncated", real=True)
refuse("inspect", "c3d too short", inspect_(c3d(lambda b: b[:700])), "too short", real=True)
refuse("inspect", "c3d parameter block in the data", inspect_(c3d(c3d_byte(lambda r: 0, 200))),
       "processor type 65", real=True)
refuse("inspect", "c3d parameter block outside", inspect_(c3d(chain(lambda b: b[:1500], c3d_byte(lambda r: 0, 200)))),
       "parameter block 200 is outside the file", real=True)
refuse("inspect", "c3d POINT:USED too large", inspect_(c3d(lambda b: (lambda r: (
    struct.pack_into("<h", r, c3d_params(b)["POINT:USED"]["data"], 500), bytes(r))[1])(bytearray(b)))),
    "truncated", real=True)

accept("inspect", "c3d converted to DEC", inspect_(c3d(c3d_to_dec)), same_markers_as(RC3D), real=True)
accept("inspect", "c3d without its extension", inspect_(lambda ctx: copy_in(ctx, real(C3D), "capture.dat")),
       same_markers_as(RC3D), real=True)
accept("inspect", "c3d UTF-8 label", inspect_(c3d(c3d_label(4, "Knöchel".encode()))),
       lambda ctx, out: json.loads(out)["labels"][4] == "Knöchel" or pytest.fail(out), real=True)
accept("inspect", "c3d MIPS/SGI (big-endian)", inspect_(lambda ctx: synthetic_big_endian_c3d(ctx)),
       lambda ctx, out: json.loads(out)["n_markers"] == 5 or pytest.fail(out), real=True)

# =============================================================================================
# inspect: QTM MAT exports
# =============================================================================================


def set_top(field, value):
    def edit(top, lab):
        top[0, 0][field] = value
    return edit


def set_lab(field, value_fn):
    def edit(top, lab):
        lab[0, 0][field] = value_fn(lab[0, 0][field])
    return edit


for label, value, words in [("NaN", np.nan, ("FrameRate is nan",)), ("inf", np.inf, ("FrameRate is inf",)),
                            ("text", np.array(["100"]), ("FrameRate is",)), ("0", 0.0, ("FrameRate is 0",))]:
    refuse("inspect", f"qtm mat FrameRate {label}", inspect_(lambda ctx, v=value: qtm_mat(ctx, set_top("FrameRate", v))),
           *words)
refuse("inspect", "qtm mat duplicate labels", inspect_(lambda ctx: qtm_mat(ctx, set_lab(
    "Labels", lambda v: np.array([[v[0, 0], v[0, 0]] + list(v[0, 2:])], dtype=object)))),
    "Trajectories.Labeled.Labels", "is given to markers 1 and 2")
refuse("inspect", "qtm mat complex data", inspect_(lambda ctx: qtm_mat(ctx, set_lab("Data", lambda v: v + 1j))),
       "Trajectories.Labeled.Data", "complex")
refuse("inspect", "qtm mat infinite coordinate", inspect_(lambda ctx: qtm_mat(ctx, set_lab(
    "Data", lambda v: np.where(np.arange(v.size).reshape(v.shape) == 5, np.inf, v)))), "= inf at frame")
refuse("inspect", "qtm mat StartFrame fractional", inspect_(lambda ctx: qtm_mat(ctx, set_top("StartFrame", 1.5))),
       "StartFrame is 1.5")
refuse("inspect", "qtm mat Count disagreeing", inspect_(lambda ctx: qtm_mat(ctx, set_lab("Count", lambda v: v + 1))),
       "Count is 16 but Labels has 15")
refuse("inspect", "qtm mat Frames disagreeing", inspect_(lambda ctx: qtm_mat(ctx, set_top("Frames", 7.0))),
       "Frames is 7 but")
refuse("inspect", "qtm mat two variables", inspect_(lambda ctx: qtm_mat(
    ctx, lambda top, lab: {"a": top, "b": np.zeros(3)})), "MAT file with variables ['a', 'b']")
refuse("inspect", "qtm mat only unidentified", inspect_(lambda ctx: qtm_mat(ctx, lambda top, lab: {
    "cap": {"FrameRate": 100.0, "Trajectories": {"Unidentified": {"Count": 3.0}}}})), "no labelled trajectories")
accept("inspect", "qtm mat of the default study", inspect_(lambda ctx: copy_in(ctx, QMAT, "EXPORT.MAT")),
       same_markers_as(lambda: QMAT))

# =============================================================================================
# inspect: what is no file to read
# =============================================================================================

refuse("inspect", "a directory", inspect_(folder), "is a directory")
refuse("inspect", "a FIFO", inspect_(fifo), "is a FIFO", subprocess=True)
refuse("inspect", "a FIFO (in-process)", inspect_(fifo), "is a FIFO")
refuse("inspect", "/dev/zero", inspect_(special("/dev/zero")), "character device", subprocess=True)
refuse("inspect", "/dev/urandom", inspect_(special("/dev/urandom")), "character device", subprocess=True)
refuse("inspect", "/dev/null", inspect_(special("/dev/null")), "character device")
refuse("inspect", "a missing file", inspect_(lambda ctx: ctx.tmp / "absent.tsv"), "no such file")
refuse("inspect", "a broken symbolic link", inspect_(lambda ctx: (ctx.tmp / "link.mat").symlink_to(
    ctx.tmp / "gone.mat") or ctx.tmp / "link.mat"), "no such file")
refuse("inspect", "random bytes", inspect_(lambda ctx: (ctx.tmp / "noise.dat").write_bytes(
    np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes()) and ctx.tmp / "noise.dat"),
    "unsupported file")
refuse("inspect", "a licence text named .txt", inspect_(lambda ctx: copy_in(
    ctx, real("qtm/LICENSE-qtm2014_two_markers_120hz.txt"), "notes.txt")), "without a QTM header line", real=True)
accept("inspect", "a symbolic link to a recording", inspect_(lambda ctx: (ctx.tmp / "link.mat").symlink_to(GW)
                                                           or ctx.tmp / "link.mat"), same_recording_as(GW))

# =============================================================================================
# calibrate
# =============================================================================================

CAL = "calibrate"
refuse(CAL, "a directory", calibrate_(folder), "is a directory", subprocess=True)
refuse(CAL, "a directory (in-process)", calibrate_(folder), "is a directory")
refuse(CAL, "a FIFO", calibrate_(fifo), "is a FIFO", subprocess=True)
refuse(CAL, "/dev/zero", calibrate_(special("/dev/zero")), "character device", subprocess=True)
refuse(CAL, "/dev/urandom", calibrate_(special("/dev/urandom")), "character device", subprocess=True)
refuse(CAL, "a missing file", calibrate_(lambda ctx: ctx.tmp / "absent.mat"), "no such file")
refuse(CAL, "a C3D file", calibrate_(lambda ctx: copy_in(ctx, real(C3D))), "not a GaitWatch recording",
       "C3D file", real=True)
refuse(CAL, "a QTM TSV export", calibrate_(lambda ctx: copy_in(ctx, real(TSV14))), "not a GaitWatch recording",
       "QTM TSV export", real=True)
refuse(CAL, "a QTM TSV export with a byte-order mark", calibrate_(tsv(R26, lambda b: b"\xef\xbb\xbf" + b)),
       "not a GaitWatch recording", "QTM TSV export", real=True)
refuse(CAL, "a QTM MAT export", calibrate_(lambda ctx: copy_in(ctx, QMAT)), "not a GaitWatch recording")
refuse(CAL, "random bytes", calibrate_(lambda ctx: (ctx.tmp / "x.bin").write_bytes(
    np.random.default_rng(1).integers(0, 256, 5120, dtype=np.uint8).tobytes()) and ctx.tmp / "x.bin"),
    "not a GaitWatch recording")
refuse(CAL, "a text file", calibrate_(lambda ctx: copy_in(ctx, REPO_ROOT / "README.md")),
       "not a GaitWatch recording")
refuse(CAL, "an empty file", calibrate_(lambda ctx: (ctx.tmp / "e.mat").write_bytes(b"") or ctx.tmp / "e.mat"),
       "not a GaitWatch recording")
refuse(CAL, "SD dump of 22 channels", calibrate_(lambda ctx: sd_dump(ctx, [(SD["NChannels"], b"\x16")], src=GYRO)),
       "not a GaitWatch recording", "byte 5 is 22")
for opt, values in [("--turn-angle", ("0", "-180", "nan", "inf", "abc")), ("--min-static", ("0", "-1")),
                    ("--channel", ("0", "99", "abc")), ("--tolerance", ("nan", "inf", "-5")),
                    ("--date", ("2024-13-01", "yesterday"))]:
    for v in values:
        refuse(CAL, f"gyro {opt} {v}", calibrate_(lambda ctx: GYRO, "--channel", "7", opt, v,
                                                   named=opt), repr(v))
refuse(CAL, "gyro --turn-angle 0 (a process)", calibrate_(lambda ctx: GYRO, "--channel", "7", "--turn-angle", "0",
                                                         named="--turn-angle"), "'0'", subprocess=True)
refuse(CAL, "gyro --static backwards", calibrate_(lambda ctx: GYRO, "--channel", "7", "--static", "500:300",
                                                 named="--static"), "0 <= START < STOP")
refuse(CAL, "gyro --static text", calibrate_(lambda ctx: GYRO, "--channel", "7", "--static", "a:b",
                                            named="--static"), "START:STOP")
refuse(CAL, "acc2 --min-duration 0", calibrate_(lambda ctx: ACC, "--channel", "9", "--min-duration", "0",
                                               kind="acc2", named="--min-duration"), "'0'")
refuse(CAL, "ellipsoid --radius 0", calibrate_(lambda ctx: GYRO, "--channels", "23", "--radius", "0",
                                              kind="ellipsoid", named="--radius"), "'0'")
refuse(CAL, "ellipsoid --channels 0,1,2", calibrate_(lambda ctx: GYRO, "--channels", "0,1,2", kind="ellipsoid",
                                                    named="--channels"), "channel numbers are 1..23")
refuse(CAL, "gyro from the accelerometer's manoeuvre", calibrate_(lambda ctx: ACC, "--channel", "7"),
       "scale -3 counts per deg/s is -49 %", "--accept-scale-change")


refuse(CAL, "gyro from the accelerometer's manoeuvre, --profile", calibrate_(
    lambda ctx: ACC, "--channel", "7", "--profile", "{tmp}/new.toml"), "-49 %", "Nothing written")
refuse(CAL, "gyro SampFreq inf", calibrate_(lambda ctx: gw_mat(ctx, src=GYRO, SampFreq=np.inf)), "SampFreq is inf")
refuse(CAL, "gyro SampFreq NaN", calibrate_(lambda ctx: gw_mat(ctx, src=GYRO, SampFreq=np.nan)), "SampFreq is nan")
refuse(CAL, "gyro data in physical units", calibrate_(lambda ctx: gw_mat(
    ctx, src=GYRO, data=lambda d: (d.astype(float) - 11591.0) / -5.84)), "fractional values")
refuse(CAL, "gyro 24 channels", calibrate_(lambda ctx: gw_mat(
    ctx, src=GYRO, data=lambda d: np.hstack([d, d[:, :1]]), NChannels=np.uint16(24),
    NSamples=np.uint32(_gw_source(GYRO)[0].shape[0] * 24), ChannelNames=np.array(["ch"] * 24))),
    "not a GaitWatch recording")
refuse(CAL, "gyro date month 13", calibrate_(lambda ctx: gw_mat(
    ctx, src=GYRO, time_begin=np.array([[0, 0, 8, 0, 10, 13, 13]], np.uint8))), "month 13")
refuse(CAL, "gyro of a recording without samples", calibrate_(lambda ctx: gw_mat(
    ctx, src=GYRO, data=np.zeros((0, 23), np.int16), NSamples=np.uint32(0))), "")
refuse(CAL, "--profile onto an existing file", calibrate_(
    lambda ctx: (ctx.tmp / "new.toml").write_text("keep") and GYRO, "--channel", "7", "--profile",
    "{tmp}/new.toml", named="new.toml"), "exists")
refuse(CAL, "--profile is a directory", calibrate_(
    lambda ctx: (ctx.tmp / "prof").mkdir() or GYRO, "--channel", "7", "--profile", "{tmp}/prof",
    named="--profile"), "is a directory")
refuse(CAL, "--base-profile without a constant", calibrate_(
    lambda ctx: profile_file(ctx, lambda t: t.replace("y = { k = -5.84, b = 11591.0 }\n", "")) and GYRO,
    "--channel", "7", "--base-profile", "{tmp}/device.toml", named="device.toml"),
    "calibration.gyro.left_shank.y is missing")
refuse(CAL, "--base-profile with a constant as text", calibrate_(
    lambda ctx: profile_file(ctx, lambda t: t.replace("k = -5.84", 'k = "-5.84"')) and GYRO,
    "--channel", "7", "--base-profile", "{tmp}/device.toml", named="device.toml"),
    "calibration.gyro.left_shank.y.k", "not a finite number")
refuse(CAL, "--base-profile a directory", calibrate_(
    lambda ctx: (ctx.tmp / "d.toml").mkdir() or GYRO, "--channel", "7", "--base-profile", "{tmp}/d.toml",
    named="d.toml"), "is a directory")

accept(CAL, "gyro on its manoeuvre", calibrate_(lambda ctx: GYRO, "--channel", "7", "--json"), gyro_result_is_true)
accept(CAL, "gyro on its manoeuvre as an SD dump", calibrate_(lambda ctx: sd_dump(ctx, src=GYRO), "--channel", "7",
                                                             "--json"), gyro_result_is_true)
accept(CAL, "gyro on its manoeuvre with whole doubles", calibrate_(lambda ctx: gw_mat(
    ctx, src=GYRO, data=lambda d: d.astype(float)), "--channel", "7", "--json"), gyro_result_is_true)


def _flagged_not_silent(ctx, out):
    res = json.loads(out)
    assert res["scale"] == pytest.approx(-3.0, abs=0.1)
    assert any("-49 %" in f for f in res["flags"]), res["flags"]  # kept on request, still flagged


accept(CAL, "gyro from the accelerometer's manoeuvre, --accept-scale-change", calibrate_(
    lambda ctx: ACC, "--channel", "7", "--accept-scale-change", "--json"), _flagged_not_silent)

# =============================================================================================
# simulate (every case is refused before anything is simulated)
# =============================================================================================

SIM = "simulate"
refuse(SIM, "into an existing file", simulate_(lambda ctx: (ctx.tmp / "existing").write_text("x")
                                              and ctx.tmp / "existing"),
       "exists and is not a folder")
refuse(SIM, "into an existing file (a process)", simulate_(lambda ctx: (ctx.tmp / "o").write_text("x")
                                                           and ctx.tmp / "o"), "not a folder", subprocess=True)
refuse(SIM, "below a file", simulate_(lambda ctx: (ctx.tmp / "f").write_text("x") and ctx.tmp / "f" / "study"),
       "a folder above OUT_DIR")
refuse(SIM, "over an existing study", simulate_(lambda ctx: (ctx.tmp / "s").mkdir() or (
    ctx.tmp / "s" / "study.toml").write_text("x") and ctx.tmp / "s", named="study.toml"), "exists", "--overwrite")
for opt, v, words in [("--subjects", "0", "n_subjects must be a whole number >= 1"),
                      ("--subjects", "-1", "--subjects -1"), ("--subjects", "1.5", "invalid int value: '1.5'"),
                      ("--trials-per-experiment", "0", "trials_per_experiment must be"),
                      ("--noise-scale", "nan", "--noise-scale nan"), ("--noise-scale", "-1", "--noise-scale -1.0"),
                      ("--noise-scale", "inf", "finite number >= 0"), ("--seed", "-1", "seed must be a whole number"),
                      ("--seed", "abc", "invalid int value: 'abc'")]:
    refuse(SIM, f"{opt} {v}", simulate_(lambda ctx: ctx.tmp / "new", opt, v, named=opt), words)

# =============================================================================================
# study run (every case is refused when the manifest and its profile load: no report is built)
# =============================================================================================

ST = "study run"


def manifest(edit=None, profile_edit=None):
    def build(ctx):
        prof = profile_file(ctx, profile_edit) if profile_edit else None
        return one_trial_manifest(ctx, edit, prof)
    return build


def sub(old, new, count=1):
    return lambda t: t.replace(old, new, count)


refuse(ST, "[trials] as a table", study_(manifest(sub("[[trials]]", "[trials]"))), "trials is a table ([trials])",
       "[[trials]]")
refuse(ST, "[trials] as a table (a process)", study_(manifest(sub("[[trials]]", "[trials]"))), "[[trials]]",
       subprocess=True)
refuse(ST, "[subjects] as a table", study_(manifest(sub("[[subjects]]", "[subjects]"))), "subjects is a table")
refuse(ST, "no trials", study_(manifest(lambda t: t[:t.index("[[trials]]")])), "no [[trials]]")
refuse(ST, "trials as an array of strings", study_(manifest(lambda t: t[:t.index("[[trials]]")].replace(
    "\n\n[[subjects]]", '\ntrials = ["S01_normal_gait_1"]\n\n[[subjects]]'))),
       "expected an array of tables")
refuse(ST, "profile without a constant", study_(manifest(profile_edit=sub("y = { k = -5.84, b = 11591.0 }\n", "")),
                                                named=lambda ctx: str(ctx.tmp / "device.toml")),
       "device_profile", "calibration.gyro.left_shank.y is missing")
refuse(ST, "profile constant as text", study_(manifest(profile_edit=sub("k = -5.84", 'k = "abc"')),
                                              named=lambda ctx: str(ctx.tmp / "device.toml")),
       "calibration.gyro.left_shank.y.k", "'abc' is not a finite number")
refuse(ST, "profile constant boolean", study_(manifest(profile_edit=sub("k = -5.84", "k = true")),
                                              named=lambda ctx: str(ctx.tmp / "device.toml")),
       "calibration.gyro.left_shank.y.k", "True")
refuse(ST, "profile constant NaN", study_(manifest(profile_edit=sub("k = -5.84", "k = nan")),
                                          named=lambda ctx: str(ctx.tmp / "device.toml")), "nan")
refuse(ST, "profile without b", study_(manifest(profile_edit=sub("k = -5.84, b = 11591.0", "k = -5.84")),
                                       named=lambda ctx: str(ctx.tmp / "device.toml")), "missing key 'b'")
refuse(ST, "profile S ragged", study_(manifest(profile_edit=sub("b = [-23.69, -6.95, 22.85]", "b = [-23.69, -6.95]")),
                                      named=lambda ctx: str(ctx.tmp / "device.toml")), "S must be 3x3 and b 3 values")
refuse(ST, "profile calibration date month 13", study_(manifest(profile_edit=sub('calibration_date = "2013-12-10"',
                                                                                     'calibration_date = "2013-13-10"')),
                                                       named=lambda ctx: str(ctx.tmp / "device.toml")),
       "calibration_date is '2013-13-10'")
refuse(ST, "profile channel 2.5", study_(manifest(profile_edit=sub("channel = 2\n", "channel = 2.5\n")),
                                         named=lambda ctx: str(ctx.tmp / "device.toml")), "channels[1].channel")
refuse(ST, "profile axis upper case", study_(manifest(profile_edit=sub('axis = "z"', 'axis = "Z"')),
                                             named=lambda ctx: str(ctx.tmp / "device.toml")), "axis 'Z'")
refuse(ST, "profile [[channels]] as a table", study_(manifest(profile_edit=lambda t: t.replace(
    "[[channels]]", "[channels]", 1).replace("[[channels]]", "[[more_channels]]")),
    named=lambda ctx: str(ctx.tmp / "device.toml")), "channels is a table ([channels])")
refuse(ST, "profile missing", study_(lambda ctx: one_trial_manifest(ctx, profile=ctx.tmp / "gone.toml")),
       "device_profile", "does not exist")
refuse(ST, "profile a directory", study_(lambda ctx: (ctx.tmp / "p.toml").mkdir() or one_trial_manifest(
    ctx, profile=ctx.tmp / "p.toml")), "device_profile", "is a directory")
refuse(ST, "unknown key (a misspelt qualisys_tsv)", study_(manifest(sub(
    "experiment = ", 'qualisys_tvs = "x.tsv"\nexperiment = '))), "unknown key 'qualisys_tvs'")
refuse(ST, "unknown top-level key", study_(manifest(sub("name = ", 'nmae = "x"\nname = '))), "unknown key 'nmae'")
refuse(ST, "gaitwatch file missing", study_(manifest(lambda t: re.sub(r'gaitwatch = "[^"]*"',
                                                                      'gaitwatch = "nowhere.mat"', t))),
       "trials[0]", "does not exist")
refuse(ST, "gaitwatch file a directory", study_(manifest(lambda t: re.sub(
    r'gaitwatch = "[^"]*"', f'gaitwatch = "{STUDY_DIR / "gaitwatch"}"', t))), "is a directory")
refuse(ST, "gaitwatch file a FIFO", study_(lambda ctx: fifo(ctx) and one_trial_manifest(ctx, lambda t: re.sub(
    r'gaitwatch = "[^"]*"', f'gaitwatch = "{ctx.tmp / "pipe.mat"}"', t))), "is a FIFO")
refuse(ST, "not TOML", study_(manifest(sub("format_version = 1", "format_version = "))), "not valid TOML")
refuse(ST, "a name with a raw newline", study_(manifest(sub('"one trial"', '"one\ntrial"'))), "not valid TOML")
refuse(ST, "not UTF-8", study_(lambda ctx: one_trial_manifest(ctx) and (ctx.tmp / "study.toml").write_bytes(
    (ctx.tmp / "study.toml").read_bytes().replace(b"one trial", b"one tri\xe9l")) and ctx.tmp / "study.toml"),
    "not UTF-8")
refuse(ST, "unknown experiment", study_(manifest(sub('experiment = "normal_gait"', 'experiment = "running"'))),
       "experiment 'running'")
refuse(ST, "duplicate trial id", study_(manifest(lambda t: t + t[t.index("[[trials]]"):])), "duplicate trial id")
refuse(ST, "format_version as text", study_(manifest(sub("format_version = 1", 'format_version = "1"'))),
       "format_version is '1'")
refuse(ST, "height as text", study_(manifest(sub("height_m = 1.7", 'height_m = "1.7"'))), "height_m = '1.7'")
refuse(ST, "height boolean", study_(manifest(sub("height_m = 1.7", "height_m = true"))), "height_m = True")
refuse(ST, "simulation seed fractional", study_(manifest(sub("[[subjects]]", '[simulation]\nseed = 1.5\n'
                                                             'generator = "x"\n\n[[subjects]]'))), "seed")
refuse(ST, "a folder without study.toml", study_(lambda ctx: (ctx.tmp / "empty").mkdir() or ctx.tmp / "empty",
                                                 named="study.toml"), "no study manifest")
refuse(ST, "/dev/zero as the manifest", study_(special("/dev/zero")), "character device", subprocess=True)
refuse(ST, "--only an unknown report", study_(manifest(), "--only", "nonsense", named="--only"), "nonsense")


# =============================================================================================
# running the cases
# =============================================================================================

class _Hang(Exception):
    pass


def _in_process(argv):
    """(exit status, stdout, stderr) of ``gaitwatch argv`` run in this process, with a time limit."""
    out, err = io.StringIO(), io.StringIO()

    def alarm(signum, frame):
        raise _Hang(f"gaitwatch {' '.join(argv)}: still running after {TIMEOUT_S} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, TIMEOUT_S)
    try:
        with redirect_stdout(out), redirect_stderr(err):
            try:
                status = cli.main(argv)
            except SystemExit as exc:  # argparse refusing an option
                status = exc.code if isinstance(exc.code, int) else 1
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return status, out.getvalue(), err.getvalue()


def _limits():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))


def _start_process(argv, cwd):
    return subprocess.Popen([sys.executable, "-m", "gaitwatch_lib", *argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_limits)


@pytest.fixture(scope="module")
def processes(tmp_path_factory):
    """Every ``subprocess`` case started at once (they take seconds each, mostly imports)."""
    started = {}
    for c in CASES:
        if not c.subprocess:
            continue
        ctx = Ctx(tmp_path_factory.mktemp("process"))
        try:
            argv = c.make(ctx)
        except pytest.skip.Exception:
            continue
        started[c.name] = (ctx, _start_process(argv, ctx.tmp))
    yield started
    for _ctx, proc in started.values():
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _finish(proc):
    try:
        out, err = proc.communicate(timeout=SUBPROCESS_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"still running after {SUBPROCESS_TIMEOUT_S} s (a hang?); stderr: {err[-2000:]}")
    return proc.returncode, out, err


def _case_id(c: Case) -> str:
    return f"{c.command}: {c.name}"


@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_case(case, tmp_path, processes):
    if case.subprocess:
        if case.name not in processes:
            require_real("qtm")  # skipped above for want of the real data: skip (or fail on CI) here
        ctx, proc = processes[case.name]
        status, out, err = _finish(proc)
    else:
        ctx = Ctx(tmp_path)
        argv = case.make(ctx)
        status, out, err = _in_process(argv)
    assert "Traceback" not in err, err
    if case.expect == "accepted":
        assert status == 0, f"refused a valid input: {err}"
        case.check(ctx, out)
        return
    assert status not in (0, None), f"accepted: {out[:500]}"
    assert ctx.named and Path(ctx.named).name in err or ctx.named in err, \
        f"the message does not name {ctx.named}: {err}"
    for w in case.words:
        assert w in err, f"the message does not say {w!r}: {err}"
    assert not (ctx.tmp / "out").exists(), "a refused study run wrote outputs"
    assert not (ctx.tmp / "new.toml").exists() or (ctx.tmp / "new.toml").read_text() == "keep", \
        "a refused calibration wrote (or replaced) its profile"


def test_the_corpus():
    """At least 120 cases, every command, both outcomes, each with what its message must say."""
    names = [_case_id(c) for c in CASES]
    assert len(names) == len(set(names)), [n for n, k in Counter(names).items() if k > 1]
    counts = corpus_counts()
    assert counts["cases"] >= 120 and counts["refused"] + counts["accepted"] == counts["cases"]
    assert counts["accepted"] >= 20 and counts["refused"] >= 120
    assert {c.command for c in CASES} == {"inspect", "calibrate", "simulate", "study run"}
    assert all(c.expect in ("refused", "accepted") for c in CASES)
    assert all(c.check is not None for c in CASES if c.expect == "accepted")
    assert sum(c.subprocess for c in CASES) >= 8
