"""Emit C for a model's function families, compile it, cache it, load it.

One translation unit per generated function (CasADi's CodeGenerator), grouped in families
(dynamics, energies, kinematics, ...), plus the mass-matrix assembly rendered from
``templates/crba.c.j2``. Every function has CasADi's fixed signature
``int f(const double** arg, double** res, long long* iw, double* w, int mem)`` and a
``f_work`` metadata function; the caller owns the memory and nothing is global and mutable.

The cache
---------
A build lives in the folder ``<slug>-<key[:16]>`` of the cache (:func:`cache_dir`), where
``<slug>`` is the model's name reduced to ``[A-Za-z0-9_.-]`` (so no name can place a build
outside the cache) and ``key`` is a sha256 over everything that determines the binary except
the compiler (:func:`build_key`): the model topology, the package and generator versions,
the generator's own source (every ``.py`` under ``hbe_sym/derive/`` and ``hbe_sym/codegen/``,
``hbe_sym/backend.py``, ``hbe_sym/body/model.py`` (the parameter layout the code reads),
``body/charts.py``, ``body/strength.py`` and
every ``templates/**/*.j2``: :func:`generator_sources`; a test checks that every hbe_sym module
these import is among them), CasADi's
version, the flags, the machine (and the CPU, for ``-march=native``). Parameters are runtime
inputs, so a new subject of the same topology reuses the build.

The compiler is recorded in the manifest instead of the key, so that a cache hit needs no
compiler (a prebuilt cache works on a machine without gcc): the manifest holds the compiler's
``--version`` line and a fingerprint of its executable (resolved path, size, mtime). On a hit,

- with no compiler installed (``$CC`` or ``gcc`` not on the PATH), the build is used as is;
- with the recorded executable unchanged (same fingerprint), it is used without running it;
- otherwise ``cc --version`` runs once, and a different compiler rebuilds the folder.

The manifest also records the library's size and sha256, checked before the library is
loaded: a folder whose manifest is missing, truncated or not valid JSON, whose key differs,
or whose library is missing, empty, truncated or altered is rebuilt in place; when it cannot
be rebuilt (no compiler), a :class:`BuildError` names the folder and the damage. A damaged
library is never handed to the dynamic loader. The library's file name carries its hash
(``libhbe-<sha256[:16]>.so``), so a rebuilt library is never confused with one already
loaded in the process from the same path.

A build is made in a temporary folder and renamed into place only when it succeeded, so a
failed or interrupted build never leaves a half folder; a rebuild (``force=True``, or of a
damaged folder) swaps the new folder in and only then removes the old one.
"""

from __future__ import annotations

import ctypes
import hashlib
import heapq
import importlib.resources
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from .families import CRBA_STRIDE, iter_families
from .split import SplitError, rewrite_unit
from .sympy_kernels import joint_kernels, render_kernel

__all__ = ["BuildError", "Library", "build_library", "cache_dir", "build_key", "generator_sources",
           "template_files", "model_slug", "CODEGEN_VERSION", "DEFAULT_FLAGS", "PIECE_STATEMENTS", "FILE_STATEMENTS"]

#: bump when the emitted code changes for the same topology (the generator's source is
#: hashed too, so this is a readable marker rather than the only guard)
CODEGEN_VERSION = "23"

PACKAGE = Path(__file__).resolve().parents[1]


def _find_templates() -> Path:
    """The folder of the C templates: the package ``hbe_sym.templates``, found with
    ``importlib.resources`` (an editable install maps it to the checkout's ``templates/``
    through setup.py's ``package_dir``, a wheel holds it as ``hbe_sym/templates/``); else the
    ``templates/`` folder beside the package (a checkout imported without being installed, or
    installed before the mapping). Whether it holds templates is checked when a build needs
    them (:func:`template_files`)."""
    try:
        found = importlib.resources.files("hbe_sym.templates")
    except ModuleNotFoundError:
        found = None
    if isinstance(found, Path) and found.is_dir():
        return found
    return PACKAGE.parent / "templates"


#: the C templates' folder (:func:`_find_templates`); the build key names its files relative
#: to its parent (``templates/crba.c.j2``), so a checkout and a wheel of the same sources
#: have the same key
TEMPLATES = _find_templates()

#: the build happens on the user's machine, so it may target the host CPU; errno is never
#: read, so libm calls need not set it (lets gcc fuse sin/cos into sincos and inline sqrt)
DEFAULT_FLAGS = ("-O2", "-march=native", "-fno-math-errno", "-fPIC", "-std=c99", "-Wall", "-Wextra")

#: statements per function of a generated unit: CasADi's straight-line body is cut into
#: functions of about this many statements (:mod:`.split`), because gcc's time on one
#: straight-line function grows faster than linearly with its length (10k statements of the
#: hybrid dynamics' derivative: 3.2 s of gcc -O2 as one function, 1.0 s as functions of 300;
#: the inverse dynamics, 22k statements: 14.3 s whole, 2.6 s in functions of 1000)
PIECE_STATEMENTS = 1000
#: statements per file: a unit with more is spread over several files that the cores compile
#: side by side (the derivative of the hybrid dynamics, 315k statements, makes 16 files)
FILE_STATEMENTS = 20000
#: functions kept whole (rewritten branch-free, not cut), by measurement: Hamilton's equations
#: (a reverse-mode gradient: 3.7k of its values cross the cuts) ran 9.4 µs from CasADi's code
#: and 14 µs cut into pieces of 1000 (12.7 µs in pieces of 8000), 9.1 µs whole; every other
#: function ran as fast or faster cut (A/B on the 270-DOF body, gcc 12 -O2)
WHOLE_UNITS = frozenset({"hamilton"})
#: the optimisation level of the cut units' files when the flags are the default ones, by
#: measurement: cut, -O1 compiles in 0.65-0.73x the time of -O2 (the 270-DOF body's hd_dot:
#: 25.8 s against 35.3 s of gcc CPU; id 1.7 against 2.6 s) and runs as fast (best of 15
#: rounds: id 7.0 against 7.2 µs, hd 62-71 against 66-73 µs, hd_dot within the noise of a
#: shared machine); whole units (the templates, WHOLE_UNITS) keep -O2
CUT_OPT = "-O1"

#: the manifest entries a cached build must have to be used
_MANIFEST_FIELDS = {"key": str, "prefix": str, "library": str, "library_sha256": str, "library_size": int,
                    "functions": dict, "compiler": dict}


class BuildError(RuntimeError):
    """A generation or compile step failed; ``stderr`` carries the compiler's output."""

    def __init__(self, message: str, stderr: str = "", command: list | None = None):
        super().__init__(message + (f"\n--- compiler output ---\n{stderr}" if stderr else ""))
        self.stderr = stderr
        self.command = command


def cache_dir() -> Path:
    """Where builds live: ``$HBE_SYM_CACHE``, else ``generated/`` of a source checkout, else
    ``~/.cache/hbe_sym``."""
    env = os.environ.get("HBE_SYM_CACHE")
    if env:
        return Path(env)
    repo_generated = PACKAGE.parent / "generated"
    if repo_generated.is_dir() and os.access(repo_generated, os.W_OK):
        return repo_generated
    return Path.home() / ".cache" / "hbe_sym"


def model_slug(name: str) -> str:
    """A model name as a safe folder-name part: ``[A-Za-z0-9_.-]``, no leading dot, at most 64
    characters (accents are dropped, anything else becomes ``_``; the build key that follows
    it in the folder name keeps distinct models apart)."""
    text = unicodedata.normalize("NFKD", str(name)).encode("ascii", "ignore").decode()
    text = re.sub(r"[^A-Za-z0-9_.-]+", "_", text)
    text = re.sub(r"\.{2,}", "_", text).lstrip("._-")[:64].rstrip(".")
    return text or "model"


def _compiler() -> str:
    return os.environ.get("CC") or "gcc"


def _compiler_fingerprint(cc: str) -> dict | None:
    """The compiler's executable (resolved path, size, mtime) without running it; None if absent."""
    exe = shutil.which(cc)
    if exe is None:
        return None
    real = os.path.realpath(exe)
    try:
        st = os.stat(real)
    except OSError:
        return None
    return {"path": real, "size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _compiler_id(cc: str) -> str:
    """The first line of ``cc --version`` (runs the compiler)."""
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
    except FileNotFoundError:
        raise BuildError(f"C compiler {cc!r} not found; install gcc or set CC to a C compiler") from None
    except (OSError, subprocess.SubprocessError) as e:
        raise BuildError(f"C compiler {cc!r} cannot be run ({e}); install gcc or set CC to a C compiler") from None
    return out.stdout.splitlines()[0] if out.stdout else cc


def template_files() -> list[Path]:
    """Every C template (``**/*.j2``) of :data:`TEMPLATES`; a :class:`BuildError` when there
    is none (a build must not hash an empty template set and then fail to render)."""
    files = sorted(TEMPLATES.glob("**/*.j2"))
    if not files:
        what = "is empty (no *.j2 files)" if TEMPLATES.is_dir() else "does not exist"
        raise BuildError(
            f"no C templates found: the templates folder {TEMPLATES} {what}; the package "
            f"hbe_sym.templates (the repository's templates/ folder) must hold the *.j2 files "
            f"(reinstall hbe-sym: pip install . or pip install -e . in a checkout)")
    return files


def generator_sources() -> list[Path]:
    """The files whose content determines the generated code (all part of the build key)."""
    # body/model.py: the Model's parameter layout (param_vector) that the generated code reads;
    # body/charts.py: the joints' rotation sequences, whose formulas the generated code holds;
    # body/strength.py: the torque-angle term's tail that codegen/layout.py packs for the C law
    files = [*PACKAGE.glob("derive/**/*.py"), *PACKAGE.glob("codegen/**/*.py"), PACKAGE / "backend.py",
             PACKAGE / "body" / "model.py", PACKAGE / "body" / "charts.py", PACKAGE / "body" / "strength.py",
             *template_files()]
    return sorted(set(files))


def _sources_hash() -> str:
    # each file by its name relative to the folder holding hbe_sym/ or templates/, in the order
    # of those names: the hash does not depend on where the package or the templates live
    named = {f.relative_to(TEMPLATES.parent if f.is_relative_to(TEMPLATES) else PACKAGE.parent).as_posix(): f
             for f in generator_sources()}
    h = hashlib.sha256()
    for rel in sorted(named):
        data = named[rel].read_bytes()
        h.update(f"{rel}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def _cpu_id() -> str:
    # -march=native binaries are specific to the host CPU
    try:
        txt = Path("/proc/cpuinfo").read_text()
        m = re.search(r"^model name\s*:\s*(.*)$", txt, re.M)
        flags = re.search(r"^flags\s*:\s*(.*)$", txt, re.M)
        return (m.group(1) if m else "") + "|" + hashlib.sha1((flags.group(1) if flags else "").encode()).hexdigest()
    except OSError:
        return platform.processor()


def _check_flags(flags) -> tuple:
    if isinstance(flags, (str, bytes)):
        raise BuildError(f"flags must be a sequence of compiler flags such as {list(DEFAULT_FLAGS)}, "
                         f"not the string {flags!r}")
    try:
        flags = tuple(flags)
    except TypeError:
        raise BuildError(f"flags must be a sequence of compiler flags, got {flags!r}") from None
    bad = [f for f in flags if not isinstance(f, str) or not f]
    if bad:
        raise BuildError(f"flags must be non-empty strings; got {bad!r} in {list(flags)}")
    return flags


def build_key(model, flags=DEFAULT_FLAGS) -> tuple[str, dict]:
    """The cache key of ``model``'s build and the inputs it hashes (the compiler is not one
    of them: it is recorded in the manifest, see the module docstring)."""
    import casadi

    flags = _check_flags(flags)
    inputs = {
        "topology": model.topology(),
        "generator": f"hbe_sym {__version__} codegen {CODEGEN_VERSION}",
        "sources": _sources_hash(),
        "casadi": casadi.__version__,
        "flags": list(flags),
        "machine": platform.machine() + ("|" + _cpu_id() if "-march=native" in flags else ""),
    }
    key = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()
    return key, inputs


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _check_cached(folder: Path, key: str) -> tuple[dict | None, str]:
    """``(manifest, "")`` when a build folder is whole and is the build of ``key``, else
    ``(None, what is wrong)``; reads files only (nothing is loaded)."""
    man_path = folder / "manifest.json"
    try:
        manifest = json.loads(man_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, "manifest.json is missing"
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        return None, f"manifest.json is unreadable or not valid JSON ({e})"
    if not isinstance(manifest, dict):
        return None, "manifest.json is not a JSON object"
    for name, typ in _MANIFEST_FIELDS.items():
        if not isinstance(manifest.get(name), typ):
            return None, f"manifest.json has no valid {name!r} entry (written by an older version?)"
    if manifest["key"] != key:
        return None, f"manifest.json is the build of key {manifest['key'][:16]}, not {key[:16]}"
    lib_name = manifest["library"]
    if Path(lib_name).name != lib_name or lib_name in ("", ".", ".."):
        return None, f"manifest.json names the library {lib_name!r}, not a file in the folder"
    lib = folder / lib_name
    try:
        size = lib.stat().st_size
    except OSError:
        return None, f"the library {lib_name} is missing"
    if size != manifest["library_size"]:
        return None, f"the library {lib_name} has {size} bytes, the manifest records {manifest['library_size']}"
    try:
        digest = _file_sha256(lib)
    except OSError as e:
        return None, f"the library {lib_name} cannot be read ({e})"
    if digest != manifest["library_sha256"]:
        return None, f"the library {lib_name} does not match its recorded sha256 (it was altered)"
    return manifest, ""


def _compiler_change(manifest: dict, cc: str) -> str:
    """Why a cached build does not fit the compiler now present ("" when it fits, or when no
    compiler is present: then the cached build is used as it is)."""
    rec = manifest["compiler"]
    fp = _compiler_fingerprint(cc)
    if fp is None or fp == rec.get("fingerprint"):
        return ""
    try:
        ident = _compiler_id(cc)
    except BuildError:
        return ""  # present but not runnable: nothing to rebuild with, use the cache
    if ident == rec.get("id"):
        return ""
    return f"it was built with {rec.get('id')!r}, the compiler {cc!r} is now {ident!r}"


_VOID_PARAMS = re.compile(
    r"(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\) \{\n)")
_VOID_RELEASE = re.compile(r"(_release\(int mem\) \{\n)")


def _clean_unused(src: str) -> str:
    """Mark the fixed-signature arguments a function does not use (warning-free -Wextra)."""
    src = _VOID_PARAMS.sub(r"\1  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n", src)
    return _VOID_RELEASE.sub(r"\1  (void)mem;\n", src)


def _render(model, prefix: str, template: str) -> str:
    """Render a C template of ``templates/`` for ``model``'s topology."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True)
    tpl = env.get_template(template)
    from .layout import c_definitions

    return tpl.render(
        layout=c_definitions(),
        prefix=prefix, model_name=model_slug(model.name), nbody=model.nbody, nv=model.nv, nq=model.nq,
        nparam=model.nparam, stride=CRBA_STRIDE,
        body_parent=", ".join(str(int(p)) for p in model.body_parent),
        joint_qadr=", ".join(str(int(a)) for a in model.joint_qadr),
        dofmask=", ".join("{" + ", ".join(str(int(x)) for x in row) + "}" for row in model.joint_dofmask),
    )


def _rewrite(path: Path, symbol: str, piece: int | None, group: int | None) -> tuple[list, dict]:
    """Rewrite a CasADi unit in place (:func:`.split.rewrite_unit`); returns the files it now
    spans (the unit first) and what the manifest records of it."""
    try:
        r = rewrite_unit(path.read_text(), symbol, piece=piece, group=group)
    except SplitError as e:
        # not of the form the rewrite knows: compiled as CasADi wrote it
        return [path.name], {"rewritten": False, "why": str(e)}
    path.write_text(r.main)
    names = [path.name]
    for k, text in enumerate(r.parts):
        part = path.with_name(f"{path.stem}_f{k}.c")
        part.write_text(text)
        names.append(part.name)
    return names, {"rewritten": True, "statements": r.n_statements, "pieces": len(r.cuts) - 1,
                   "files": len(names), "w_slots": r.n_slots}


def _generate(model, prefix: str, outdir: Path, submit=None) -> dict:
    """Write the C of every unit into ``outdir``; ``submit(name)`` is called on each file as
    soon as it is written (the compiler starts on it while the next one is generated)."""
    import casadi as ca

    submit = submit or (lambda name, cut: None)
    piece, group = PIECE_STATEMENTS, FILE_STATEMENTS
    t0 = time.perf_counter()
    functions = {}
    sources = []

    def add(name, cut=False):
        sources.append(name)
        submit(name, cut)

    # each family generated (and its files compiling) as soon as it is derived, while the next
    # one is derived: the second core has work from the first family on
    t_derive = 0.0
    families = iter_families(model, prefix)
    while True:
        t1 = time.perf_counter()
        fam = next(families, None)
        t_derive += time.perf_counter() - t1
        if fam is None:
            break
        # the largest functions of a family first, so that gcc starts on them first
        for short, fun, in_names, out_names in sorted(fam.functions, key=lambda f: -int(f[1].n_instructions())):
            # one unit per function, its body cut into pieces over files (see PIECE_STATEMENTS)
            fname = f"{prefix}_{short}"
            # named ports (the generated header's comments and casadi's name_in/name_out say them)
            sx_in = [fun.sx_in(k) for k in range(fun.n_in())]
            fun = ca.Function(fun.name(), sx_in, fun.call(sx_in), list(in_names), list(out_names),
                              {"allow_duplicate_io_names": True})
            cg = ca.CodeGenerator(f"{fname}.c", {"with_header": True, "casadi_int": "long long int"})
            cg.add(fun)
            cg.generate(str(outdir) + os.sep)
            path = outdir / f"{fname}.c"
            head = (f"/* {short}({', '.join(in_names)}) -> ({', '.join(out_names)}) of model "
                    f"\"{model_slug(model.name)}\": generated by hbe_sym {__version__} codegen {CODEGEN_VERSION} */\n")
            path.write_text(head + _clean_unused(path.read_text()))
            names, info = _rewrite(path, fun.name(), None if short in WHOLE_UNITS else piece, group)
            for name in names:
                add(name, info.get("pieces", 1) > 1)
            functions[short] = {
                "symbol": fun.name(),
                "family": fam.name,
                "in": [[n, int(fun.nnz_in(k))] for k, n in enumerate(in_names)],
                "out": [[n, int(fun.nnz_out(k))] for k, n in enumerate(out_names)],
                "n_instructions": int(fun.n_instructions()),
                "units": names, **info,
            }
    # the templates (they include the CasADi units' headers)
    # the mass matrix: template around the crba_data kernel
    (outdir / f"{prefix}_M.c").write_text(_render(model, prefix, "crba.c.j2"))
    add(f"{prefix}_M.c")
    # a body point's world Jacobian: template around the same kernel and the poses
    (outdir / f"{prefix}_jac.c").write_text(_render(model, prefix, "jac.c.j2"))
    add(f"{prefix}_jac.c")
    # the simulator (templates/sim.c.j2): its sizes vary per run, so it is called raw
    (outdir / f"{prefix}_sim.c").write_text(_render(model, prefix, "sim.c.j2"))
    add(f"{prefix}_sim.c")
    # small closed-form kernels from sympy's C printer
    kernels = {}
    for short, doc, inputs, outputs in joint_kernels():
        sym = f"{prefix}_{short}"
        (outdir / f"{sym}.c").write_text(render_kernel(TEMPLATES, sym, doc, inputs, outputs))
        add(f"{sym}.c")
        kernels[short] = {"symbol": sym, "family": "joint", "in": [["q6", len(inputs)]],
                          "out": [[short[-1], len(outputs)]], "n_instructions": None}
    functions["M"] = {"symbol": f"{prefix}_M", "family": "crba", "in": [["q", model.nq], ["p", model.nparam]],
                      "out": [["M", model.nv * model.nv]], "n_instructions": None}
    functions["jac"] = {"symbol": f"{prefix}_jac", "family": "crba",
                        "in": [["q", model.nq], ["p", model.nparam], ["point", 4]],
                        "out": [["J", 6 * model.nv]], "n_instructions": None}
    functions["sim"] = {"symbol": f"{prefix}_sim", "family": "sim", "raw": True, "in": [], "out": [],
                        "n_instructions": None}
    functions["passive"] = {"symbol": f"{prefix}_passive", "family": "sim", "raw": True, "in": [], "out": [],
                            "n_instructions": None}
    functions.update(kernels)
    return {"functions": functions, "sources": sources, "t_derive": t_derive,
            "t_generate": time.perf_counter() - t0 - t_derive}


class _Compiler:
    """Compiles units on ``jobs`` threads as they are submitted, the largest waiting unit
    first (longest processing time first: the longest units cannot end up last, alone on one
    core); records each unit's gcc CPU seconds (user + system, from ``wait4``), wall seconds
    and its queue, start and end times since ``t0``."""

    def __init__(self, outdir: Path, flags, cc: str, jobs: int, t0: float, cut_opt: str | None = None):
        self.outdir, self.flags, self.cc, self.t0 = outdir, list(flags), cc, t0
        # the cut units' flags: the default flags with their -O2 replaced by cut_opt
        self.cut_flags = [cut_opt if f == "-O2" else f for f in self.flags] if cut_opt else self.flags
        self.cv = threading.Condition()
        self.queue: list = []  # heap of (-size, order, name)
        self.closed = False
        self.error: BuildError | None = None
        self.units: dict = {}
        self.order = 0
        #: called as on_done(files done, files submitted) after each file compiles (a progress bar)
        self.on_done = None
        self.done = 0
        self.threads = [threading.Thread(target=self._work, daemon=True) for _ in range(max(1, jobs))]
        for t in self.threads:
            t.start()

    def submit(self, name: str, cut: bool = False) -> None:
        size = (self.outdir / name).stat().st_size
        opt = [f for f in (self.cut_flags if cut else self.flags) if f.startswith("-O")]
        with self.cv:
            self.units[name] = {"size": size, "queued_s": time.perf_counter() - self.t0, "cut": cut,
                                "opt": opt[-1] if opt else ""}
            heapq.heappush(self.queue, (-size, self.order, name))
            self.order += 1
            self.cv.notify()

    def _next(self):
        with self.cv:
            while not self.queue and not self.closed and self.error is None:
                self.cv.wait()
            if self.error is not None or not self.queue:
                return None
            name = heapq.heappop(self.queue)[2]
            self.units[name]["start_s"] = time.perf_counter() - self.t0
            return name

    def _work(self):
        while True:
            name = self._next()
            if name is None:
                return
            obj = name[:-2] + ".o"
            flags = self.cut_flags if self.units[name]["cut"] else self.flags
            cmd = [self.cc, *flags, "-c", name, "-o", obj]
            w0 = time.perf_counter()
            try:
                with tempfile.TemporaryFile() as err:
                    proc = subprocess.Popen(cmd, cwd=self.outdir, stdout=subprocess.DEVNULL, stderr=err)
                    _, status, usage = os.wait4(proc.pid, 0)
                    proc.returncode = code = os.waitstatus_to_exitcode(status)
                    err.seek(0)
                    stderr = err.read().decode(errors="replace")
            except OSError as e:
                code, stderr, usage = -1, str(e), None
            rec = self.units[name]
            rec.update({"end_s": time.perf_counter() - self.t0, "wall_s": time.perf_counter() - w0,
                        "cpu_s": (usage.ru_utime + usage.ru_stime) if usage else 0.0, "object": obj,
                        "warnings": stderr if code == 0 else ""})
            if code == 0 and self.on_done is not None:
                with self.cv:
                    self.done += 1
                    self.on_done(self.done, len(self.units))
            if code != 0:
                with self.cv:
                    if self.error is None:
                        self.error = BuildError(f"compiling {name} failed (exit {code}): {' '.join(cmd)}",
                                                stderr, cmd)
                    self.cv.notify_all()
                return

    def finish(self, cancel: bool = False) -> dict:
        """Wait for every submitted unit (``cancel``: only for those running); raises the
        first compile error."""
        with self.cv:
            self.closed = True
            if cancel:
                self.queue.clear()
            self.cv.notify_all()
        for t in self.threads:
            t.join()
        if self.error is not None and not cancel:
            raise self.error
        return self.units


def _link(outdir: Path, sources: list, units: dict, cc: str) -> dict:
    t0 = time.perf_counter()
    objs = [units[s]["object"] for s in sources]
    warnings = "".join(units[s]["warnings"] for s in sources)
    lib = "libhbe.so"
    cmd = [cc, "-shared", *objs, "-o", lib, "-lm"]
    res = subprocess.run(cmd, cwd=outdir, capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"linking {lib} failed (exit {res.returncode})", res.stderr, cmd)
    for o in objs:
        (outdir / o).unlink()
    # the file name carries the content's hash: a rebuilt library never shares a path with
    # one the process has already loaded (the dynamic loader would return the old one)
    digest = _file_sha256(outdir / lib)
    named = f"libhbe-{digest[:16]}.so"
    (outdir / lib).rename(outdir / named)
    return {"library": named, "library_sha256": digest, "library_size": (outdir / named).stat().st_size,
            "warnings": warnings, "t_link": time.perf_counter() - t0}


@dataclass
class Library:
    """A loaded build: its folder, manifest and callable functions (``functions[name]``)."""

    path: Path
    manifest: dict
    functions: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)
    cached: bool = False
    t_load: float = 0.0

    def __getitem__(self, name):
        return self.functions[name]


def _load(path: Path, manifest: dict) -> Library:
    from .._native import CFunction

    t0 = time.perf_counter()
    try:
        dll = ctypes.CDLL(str(path / manifest["library"]))
    except OSError as e:
        raise BuildError(f"{path}: the library {manifest['library']} cannot be loaded ({e})") from None
    funcs, raw = {}, {}
    for short, info in manifest["functions"].items():
        sym = info["symbol"]
        if info.get("raw"):
            # variable-size functions: the address and the library, called by their own wrapper
            try:
                raw[short] = (ctypes.cast(getattr(dll, sym), ctypes.c_void_p).value, dll)
            except AttributeError as e:
                raise BuildError(f"{path}: symbol {sym} missing from the library ({e})") from None
            continue
        try:
            fptr = getattr(dll, sym)
            work = getattr(dll, sym + "_work")
        except AttributeError as e:
            raise BuildError(f"{path}: symbol {sym} missing from the library ({e})") from None
        sz = [ctypes.c_longlong(0) for _ in range(4)]
        work.argtypes = [ctypes.POINTER(ctypes.c_longlong)] * 4
        if work(*[ctypes.byref(s) for s in sz]) != 0:
            raise BuildError(f"{path}: {sym}_work failed")
        addr = ctypes.cast(fptr, ctypes.c_void_p).value
        funcs[short] = CFunction(addr, sym, [n for _, n in info["in"]], [n for _, n in info["out"]],
                                 *[int(s.value) for s in sz], owner=dll,
                                 in_names=[n for n, _ in info["in"]], out_names=[n for n, _ in info["out"]],
                                 check_inputs=[n != "p" for n, _ in info["in"]],
                                 binary_inputs=[n == "free" for n, _ in info["in"]], label=short)
    return Library(path=path, manifest=manifest, functions=funcs, raw=raw, t_load=time.perf_counter() - t0)


def _cache_root(cache) -> Path:
    """The cache folder, created if needed; a BuildError names it when it cannot be used."""
    if cache is not None and not isinstance(cache, (str, os.PathLike)):
        raise BuildError(f"cache must be a folder path (str or Path), got {type(cache).__name__} {cache!r}")
    root = Path(cache) if cache is not None else cache_dir()
    if str(root) == "":
        raise BuildError("cache must be a folder path, got an empty string")
    if root.exists() and not root.is_dir():
        raise BuildError(f"cache folder {root} exists and is not a folder")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BuildError(f"cache folder {root} cannot be created ({e.strerror or e})") from None
    return root


def _install(tmp: Path, final: Path) -> None:
    """Rename a finished build folder into place; an existing folder is swapped out first and
    removed after. If another process installs the same build meanwhile, theirs is kept."""
    root = final.parent
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=f".old-{final.name}-", dir=root))
        try:
            final.rename(old / "build")
        except OSError:
            pass  # another process moved it first
        try:
            tmp.rename(final)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)  # another process installed theirs
        shutil.rmtree(old, ignore_errors=True)
        return
    try:
        tmp.rename(final)
    except OSError:
        # another process finished the same build first: use theirs
        shutil.rmtree(tmp, ignore_errors=True)


def _bar(model_name: str):
    """A tqdm bar over the files compiled (its total grows as the generator writes them)."""
    from tqdm import tqdm

    bar = tqdm(total=1, desc=f"[hbe_sym] compiling {model_name}", unit="file", leave=True, file=sys.stderr)

    def update(done: int, submitted: int):
        bar.total = max(submitted, done)
        bar.n = done
        bar.refresh()

    return bar, update


def build_library(model, *, cache: Path | str | None = None, flags=DEFAULT_FLAGS, force: bool = False,
                  jobs: int | None = None, verbose: bool = False, progress: bool | None = None) -> Library:
    """Generate, compile and load the C of ``model``'s topology, or load it from the cache.

    Parameters
    ----------
    model : Model.  cache : folder of builds (default :func:`cache_dir`).
    flags : compiler flags (part of the cache key).  force : rebuild even if cached (the new
        build replaces the old folder only once it has succeeded).
    jobs : parallel compile jobs (default: CPU count).
    verbose : print the build's stages and figures.  progress : a progress bar over the files
        being compiled (None: when ``verbose`` and stderr is a terminal).

    A cached build is verified before it is loaded and rebuilt when damaged or built by
    another compiler (see the module docstring); a hit needs no compiler.

    Raises
    ------
    BuildError : generation or compilation failed (carries the compiler's stderr); the cache
        folder cannot be used; a cached build is damaged and no compiler can rebuild it.
    """
    if not callable(getattr(model, "topology", None)):
        raise TypeError(f"build_library needs a Model, got {type(model).__name__}; hbe_sym.build() also takes "
                        "a Subject or a .toml file")
    flags = _check_flags(flags)
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise BuildError(f"jobs must be a positive integer, got {jobs!r}")
    cc = _compiler()
    key, inputs = build_key(model, flags)
    root = _cache_root(cache)
    slug = model_slug(model.name)
    final = root / f"{slug}-{key[:16]}"
    damage = ""
    if final.exists() and not force:
        manifest, damage = _check_cached(final, key)
        if manifest is not None:
            damage = _compiler_change(manifest, cc)
            if not damage:
                try:
                    lib = _load(final, manifest)
                except BuildError as e:
                    damage = str(e)
                else:
                    lib.cached = True
                    return lib
        if verbose:
            print(f"[hbe_sym] rebuilding {final}: {damage}")
    try:
        compiler = {"cc": cc, "id": _compiler_id(cc), "fingerprint": _compiler_fingerprint(cc)}
    except BuildError as e:
        if damage:
            raise BuildError(f"the cached build {final} cannot be used ({damage}), and it cannot be "
                             f"rebuilt: {e}") from None
        raise
    prefix = "hbe_" + key[:12]
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{slug}-", dir=root))
    except OSError as e:
        raise BuildError(f"cache folder {root} is not writable ({e.strerror or e}); set HBE_SYM_CACHE "
                         "or pass cache= to build elsewhere") from None
    bar = None
    try:
        t0 = time.perf_counter()
        comp = _Compiler(tmp, flags, cc, jobs or os.cpu_count() or 1, t0,
                         CUT_OPT if tuple(flags) == DEFAULT_FLAGS else None)
        if verbose:
            print(f"[hbe_sym] building {model.name} ({model.nv} coordinates; about a minute on two idle "
                  f"cores for the full body): deriving the dynamics, then generating and compiling C",
                  flush=True)
        if progress or (progress is None and verbose and sys.stderr.isatty()):
            bar, comp.on_done = _bar(model.name)
        try:
            gen = _generate(model, prefix, tmp, comp.submit)
        except BaseException:
            comp.finish(cancel=True)
            raise
        t_gen_end = time.perf_counter() - t0
        if verbose:
            print(f"[hbe_sym] derived in {gen['t_derive']:.2f} s, generated {len(gen['sources'])} files "
                  f"in {gen['t_generate']:.2f} s (compiling meanwhile)")
        units = comp.finish()
        if bar is not None:
            bar.close()
            bar = None
        link = _link(tmp, gen["sources"], units, cc)
        t_total = time.perf_counter() - t0
        cpu = sum(u["cpu_s"] for u in units.values())
        first = min(u["start_s"] for u in units.values())
        if verbose:
            big = sorted(units.items(), key=lambda kv: -kv[1]["cpu_s"])[:5]
            print(f"[hbe_sym] compiled {len(units)} files: {cpu:.1f} s of compiler CPU, the longest "
                  + ", ".join(f"{n[len(prefix) + 1:]} {u['cpu_s']:.1f} s" for n, u in big)
                  + f"; linked in {link['t_link']:.2f} s; total {t_total:.2f} s")
        manifest = {
            "key": key, "inputs": inputs, "compiler": compiler, "prefix": prefix, "model": model.name,
            "nq": model.nq, "nv": model.nv, "nparam": model.nparam,
            "functions": gen["functions"], "sources": gen["sources"], "library": link["library"],
            "library_sha256": link["library_sha256"], "library_size": link["library_size"],
            "warnings": link["warnings"],
            "timings": {"derive": gen["t_derive"], "generate": gen["t_generate"],
                        # compile: wall seconds from the first unit's start to the last one's end,
                        # overlapping the generation; compile_cpu: gcc's CPU seconds, all units
                        "compile": max(u["end_s"] for u in units.values()) - first,
                        "compile_cpu": cpu, "link": link["t_link"], "generated_at": t_gen_end,
                        "jobs": len(comp.threads), "load": list(os.getloadavg()), "total": t_total},
            "units": {n: {k: (round(v, 4) if isinstance(v, float) else v) for k, v in u.items()
                          if k not in ("object", "warnings")} for n, u in units.items()},
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1), encoding="utf-8")
        _install(tmp, final)
        tmp = None
    finally:
        if bar is not None:
            bar.close()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    manifest, damage = _check_cached(final, key)
    if manifest is None:
        raise BuildError(f"the build installed in {final} cannot be used: {damage}")
    return _load(final, manifest)
