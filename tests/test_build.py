"""The build's speed machinery (issue 14, §5): CasADi's units rewritten branch-free and cut
into functions over several files, compiled as they are written, the largest waiting unit
first, with every unit's compile time in the manifest.

- the rewritten code computes what CasADi's code computes, bit for bit, on random inputs,
  with missing inputs (read as zeros) and missing outputs (not written), at cuts so fine that
  most values cross one;
- a model built with its units cut into many pieces and files gives the outputs of the same
  model built from CasADi's code as it is, for every compiled function;
- the manifest reports each unit's gcc CPU and wall seconds, and the schedule started the
  largest waiting unit each time a core came free.
"""

from __future__ import annotations

import ctypes
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hbe_sym.body import examples
from hbe_sym.codegen import build as B
from hbe_sym.codegen import split
from hbe_sym.codegen.build import build_library

#: quick to compile; the rewrite's equality does not depend on the optimisation level
FAST = ("-O1", "-fPIC", "-std=c99", "-Wall", "-Wextra")


# -- the rewrite of one CasADi unit -------------------------------------------------------------

def _casadi_unit(tmp_path: Path, name: str = "tf"):
    """A CasADi function whose values are read far from where they are computed (so that they
    cross many cuts), with sin, cos, squares and divisions, and its C."""
    import casadi as ca

    rng = np.random.default_rng(3)
    x = ca.SX.sym("x", 12)
    y = ca.SX.sym("y", 4)
    vals = [x[i] for i in range(12)] + [y[i] for i in range(4)]
    for k in range(400):
        a, b = vals[rng.integers(len(vals))], vals[rng.integers(max(0, len(vals) - 30), len(vals))]
        op = k % 6
        vals.append([a * b, a + b, a - ca.sin(b), ca.cos(a) * b, a / (1.5 + b * b), ca.sqrt(1 + a * a) - b][op])
    out1 = ca.vertcat(*vals[-7:])
    out2 = ca.vertcat(*[vals[i] for i in range(20, 400, 37)])
    f = ca.Function(name, [x, y], [out1, out2])
    cg = ca.CodeGenerator(f"{name}.c", {"casadi_int": "long long int"})
    cg.add(f)
    cg.generate(str(tmp_path) + "/")
    src = B._clean_unused((tmp_path / f"{name}.c").read_text())
    return f, src


def _compile_so(tmp_path: Path, label: str, files: dict) -> ctypes.CDLL:
    folder = tmp_path / label
    folder.mkdir()
    for n, text in files.items():
        (folder / n).write_text(text)
    res = subprocess.run(["gcc", *FAST, "-Werror", "-shared", *files, "-o", "lib.so", "-lm"], cwd=folder,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return ctypes.CDLL(str(folder / "lib.so"))


def _call(lib, name, inputs, present_out=(True, True)):
    """Call the CasADi-signature function ``name``; ``None`` inputs and absent outputs are
    passed as null pointers. Returns the outputs (NaN where not written)."""
    work = getattr(lib, name + "_work")
    sz = [ctypes.c_longlong(0) for _ in range(4)]
    work(*[ctypes.byref(s) for s in sz])
    n_arg, n_res, n_iw, n_w = (int(s.value) for s in sz)
    arg = (ctypes.POINTER(ctypes.c_double) * max(n_arg, 1))()
    keep = []
    for i, x in enumerate(inputs):
        if x is not None:
            buf = np.ascontiguousarray(x, dtype=float)
            keep.append(buf)
            arg[i] = buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    outs = [np.full(7, np.nan), np.full(11, np.nan)]
    res = (ctypes.POINTER(ctypes.c_double) * max(n_res, 1))()
    for i, o in enumerate(outs):
        if present_out[i]:
            res[i] = o.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    iw = (ctypes.c_longlong * max(n_iw, 1))()
    w = np.full(max(n_w, 1), np.nan)  # the rewrite must not read w before it writes it
    fn = getattr(lib, name)
    assert fn(arg, res, iw, w.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 0) == 0
    return outs, n_w


@pytest.fixture(scope="module")
def unit(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("unit")
    f, src = _casadi_unit(tmp)
    original = _compile_so(tmp, "original", {"tf.c": src})
    return tmp, f, src, original


@pytest.mark.parametrize("piece, group", [(None, None), (7, None), (25, 60), (3, 10)])
def test_rewritten_unit_is_bit_identical(unit, piece, group):
    tmp, f, src, original = unit
    r = split.rewrite_unit(src, "tf", piece=piece, group=group)
    files = {"tf.c": r.main, **{f"tf_f{k}.c": t for k, t in enumerate(r.parts)}}
    if piece is not None:
        assert len(r.cuts) - 1 >= r.n_statements // (2 * piece)
        assert r.n_slots > 0, "values cross the cuts"
    if group is not None:
        assert len(r.parts) >= 2, "the pieces are spread over several files"
    lib = _compile_so(tmp, f"rw_{piece}_{group}", files)
    rng = np.random.default_rng(11)
    for trial in range(20):
        x, y = rng.uniform(-2, 2, 12), rng.uniform(-2, 2, 4)
        ref, _ = _call(original, "tf", [x, y])
        got, n_w = _call(lib, "tf", [x, y])
        assert n_w == r.sz_w
        for a, b in zip(got, ref):
            assert a.tobytes() == b.tobytes()
        # an independent reference: CasADi's own virtual machine
        np.testing.assert_allclose(got[0], np.asarray(f(x, y)[0]).ravel(), rtol=1e-13)
    # a missing input reads zeros, a missing output is not written
    x = rng.uniform(-2, 2, 12)
    ref, _ = _call(original, "tf", [x, None], (False, True))
    got, _ = _call(lib, "tf", [x, None], (False, True))
    assert np.isnan(got[0]).all() and got[1].tobytes() == ref[1].tobytes()


def test_rewrite_refuses_what_it_does_not_know(unit):
    _, _, src, _ = unit
    with pytest.raises(split.SplitError, match="casadi_f0"):
        split.rewrite_unit(src.replace("casadi_f0", "other_f0"), "tf")
    bad = src.replace("  return 0;\n}", "  for (;;) {}\n  return 0;\n}", 1)
    with pytest.raises(split.SplitError, match="unexpected statement"):
        split.rewrite_unit(bad, "tf", piece=5)
    with pytest.raises(split.SplitError, match="piece must be a positive integer"):
        split.rewrite_unit(src, "tf", piece=0)


# -- a whole model, cut finely, against CasADi's code as it is ------------------------------------

@pytest.fixture(scope="module")
def two_builds(tmp_path_factory):
    """The planar leg built from CasADi's code as it is, and with every unit cut into pieces
    of 150 statements over files of 300 (each in its own cache: the cut sizes are constants
    of the generator's source, which the key covers, so they are not patched in the key)."""
    model = examples.planar_leg()
    mp = pytest.MonkeyPatch()
    try:
        mp.setattr(B, "_rewrite", lambda path, symbol, piece, group: ([path.name], {"rewritten": False}))
        plain = build_library(model, cache=tmp_path_factory.mktemp("plain"), flags=FAST)
    finally:
        mp.undo()
    mp = pytest.MonkeyPatch()
    try:
        mp.setattr(B, "PIECE_STATEMENTS", 150)
        mp.setattr(B, "FILE_STATEMENTS", 300)
        cut = build_library(model, cache=tmp_path_factory.mktemp("cut"), flags=FAST)
    finally:
        mp.undo()
    return model, plain, cut


def test_cut_model_matches_casadis_code(two_builds):
    model, plain, cut = two_builds
    cut_fns = {k: v for k, v in cut.manifest["functions"].items() if v.get("rewritten")}
    assert len(cut_fns) == 20 and max(v["files"] for v in cut_fns.values()) >= 3
    assert not cut.manifest["warnings"], cut.manifest["warnings"]
    rng = np.random.default_rng(5)
    p = model.param_vector()
    compared = 0
    for short, info in plain.manifest["functions"].items():
        if info.get("raw"):
            continue
        for trial in range(3):
            args = []
            for name, n in info["in"]:
                if name == "p":
                    args.append(p)
                elif name == "free":
                    args.append(rng.integers(0, 2, n).astype(float))
                elif name == "point":
                    # the Jacobian's body index, then a point in its frame
                    args.append(np.concatenate([[float(rng.integers(0, model.nbody))], rng.uniform(-0.5, 0.5, 3)]))
                else:
                    args.append(rng.uniform(-0.5, 0.5, n))
            a, b = plain[short](*args), cut[short](*args)
            for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
                x, y = np.asarray(x), np.asarray(y)
                # the same statements in the same order: equal but for gcc's own choices on the
                # unsplit body (measured: 2 of 540 outputs of the full body's hd differ by 1 ulp)
                np.testing.assert_allclose(y, x, rtol=1e-14, atol=1e-14 * max(1.0, np.abs(x).max()))
            compared += 1
    assert compared >= 3 * 20


# -- the schedule and the manifest ------------------------------------------------------------------

def test_manifest_reports_every_units_compile_time(two_builds):
    _, _, cut = two_builds
    man = cut.manifest
    units, tm = man["units"], man["timings"]
    assert set(units) == set(man["sources"])
    for name, u in units.items():
        assert u["cpu_s"] >= 0 and u["wall_s"] > 0 and u["size"] > 0
        assert u["queued_s"] <= u["start_s"] <= u["end_s"] <= tm["total"]
    assert tm["compile_cpu"] == pytest.approx(sum(u["cpu_s"] for u in units.values()), abs=0.01)
    assert sum(u["cpu_s"] for u in units.values()) > 0.1
    for key in ("derive", "generate", "compile", "compile_cpu", "link", "total", "jobs"):
        assert tm[key] >= 0
    # every rewritten function names its files, and they are all compiled
    for info in man["functions"].values():
        for f in info.get("units", ()):
            assert f in units


def test_schedule_started_the_largest_waiting_unit(two_builds):
    """Whenever a unit started, no larger unit was waiting (queued before it started and
    started after it)."""
    _, _, cut = two_builds
    units = cut.manifest["units"]
    for name, u in units.items():
        for other, o in units.items():
            if o["queued_s"] < u["start_s"] - 1e-3 and o["start_s"] > u["start_s"] + 1e-3:
                assert o["size"] <= u["size"], f"{other} ({o['size']} B) waited while {name} ({u['size']} B) started"


def test_compiler_takes_the_longest_unit_first(tmp_path):
    """One core, a busy compiler, then units of three sizes: they run largest first."""
    def unit(name, n):
        body = "\n".join(f"  x = x * 1.0000001 + {k}.0;" for k in range(n))
        (tmp_path / name).write_text(f"double {name[:-2]}(double x);\ndouble {name[:-2]}(double x) {{\n{body}\n"
                                     "  return x;\n}\n")
        return name

    comp = B._Compiler(tmp_path, FAST, B._compiler(), 1, time.perf_counter())
    comp.submit(unit("busy.c", 1500))
    time.sleep(0.02)
    for name, n in (("small.c", 5), ("large.c", 600), ("medium.c", 60)):
        comp.submit(unit(name, n))
    units = comp.finish()
    order = sorted(units, key=lambda n: units[n]["start_s"])
    assert order == ["busy.c", "large.c", "medium.c", "small.c"]
    assert all(u["cpu_s"] > 0 for u in units.values())
    assert units["busy.c"]["cpu_s"] > units["small.c"]["cpu_s"]


def test_compile_error_names_the_unit_and_stops(tmp_path):
    (tmp_path / "good.c").write_text("int good(void);\nint good(void) { return 1; }\n")
    (tmp_path / "bad.c").write_text("int bad(void) { return }\n")
    comp = B._Compiler(tmp_path, FAST, B._compiler(), 2, time.perf_counter())
    comp.submit("good.c")
    comp.submit("bad.c")
    with pytest.raises(B.BuildError, match="compiling bad.c failed") as e:
        comp.finish()
    assert "error" in e.value.stderr
    assert not any(t.is_alive() for t in threading.enumerate() if t in comp.threads)


def test_build_shows_its_stages_and_a_bar_over_the_files(tmp_path, capsys):
    # the terminal is not silent while a model compiles: the stages, then a bar over the files
    lib = build_library(examples.pendulum(), cache=tmp_path, verbose=True, progress=True)
    cap = capsys.readouterr()
    n = len(lib.manifest["sources"])
    assert "deriving the dynamics" in cap.out and "compiled" in cap.out
    assert "compiling pendulum" in cap.err and f"{n}/{n}" in cap.err
    # a cache hit, or progress=False, draws no bar
    build_library(examples.pendulum(), cache=tmp_path, verbose=True, progress=True)
    build_library(examples.pendulum(), cache=tmp_path / "other", progress=False)
    assert "compiling pendulum" not in capsys.readouterr().err
