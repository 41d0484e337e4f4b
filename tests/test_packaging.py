"""The package ships what it reads (issue 12, §5).

- every data file of the source tree (``hbe_sym/`` and the top-level ``templates/``) is listed in
  pyproject's package data for the package that holds it (``templates/`` is the package
  ``hbe_sym.templates``, setup.py's ``package_dir``), so a wheel holds it;
- the templates and the data are found as resources of the installed package;
- a build with no templates raises a clear error instead of hashing nothing;
- the key names templates relative to their folder's parent, so a checkout (``templates/``) and a
  wheel (``hbe_sym/templates/``) of the same sources have the same key.

The wheel itself is built, installed in a fresh environment and run by ``.ci/wheel_check.sh``.
"""

from __future__ import annotations

import fnmatch
import importlib.resources
import shutil
import sys
from pathlib import Path

import pytest

import hbe_sym
from hbe_sym.body import examples
from hbe_sym.codegen import build as B
from hbe_sym.codegen.build import BuildError, build_key, build_library

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PKG = Path(hbe_sym.__file__).resolve().parent
#: where each shipped package's files live in the source tree (setup.py's package_dir)
SOURCE_DIRS = {"hbe_sym": ROOT / "hbe_sym", "hbe_sym.templates": ROOT / "templates"}
#: build outputs that live beside the sources (git-ignored), not data to ship
BUILD_OUTPUTS = ("*.pyc", "*.so", "*.o", "_native.c")


def _package_data() -> dict:
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return doc["tool"]["setuptools"]["package-data"]


def _data_files(folder: Path) -> list[Path]:
    """The non-Python files under ``folder`` (build outputs and caches left out)."""
    out = []
    for p in sorted(folder.rglob("*")):
        if not p.is_file() or "__pycache__" in p.parts or p.suffix == ".py":
            continue
        if any(fnmatch.fnmatch(p.name, pat) for pat in BUILD_OUTPUTS):
            continue
        out.append(p)
    return out


def _shipped(rel: Path, package: str, package_data: dict) -> bool:
    """Whether a file at ``rel`` (relative to ``package``'s folder) is package data: a pattern of
    the package itself matches the path, or one of the sub-package holding its folder matches
    the name (setuptools' rule: patterns are relative to their package's folder)."""
    for depth in range(len(rel.parts)):
        pkg = ".".join([package, *rel.parts[:depth]])
        tail = Path(*rel.parts[depth:]).as_posix()
        if any(fnmatch.fnmatch(tail, pat) and tail.count("/") == pat.count("/")
               for pat in package_data.get(pkg, ())):
            return True
    return False


@pytest.mark.skipif(not (ROOT / "pyproject.toml").is_file(), reason="needs the source tree")
@pytest.mark.parametrize("package", sorted(SOURCE_DIRS))
def test_every_data_file_is_package_data(package):
    data = _package_data()
    files = _data_files(SOURCE_DIRS[package])
    assert files, f"no data files under {SOURCE_DIRS[package]}"
    missing = [p.relative_to(ROOT).as_posix() for p in files
               if not _shipped(p.relative_to(SOURCE_DIRS[package]), package, data)]
    assert not missing, f"files a wheel would not ship (add them to [tool.setuptools.package-data]): {missing}"


def test_the_rule_sees_an_unlisted_file():
    """The check above would catch today's gap: data/motions/*.toml without its own pattern."""
    data = {"hbe_sym": ["data/*.toml", "data/*.csv"]}
    assert _shipped(Path("data/seats.toml"), "hbe_sym", data)
    assert not _shipped(Path("data/motions/squat.toml"), "hbe_sym", data)
    assert _shipped(Path("data/motions/squat.toml"), "hbe_sym", {**data, "hbe_sym": ["data/motions/*.toml"]})
    assert _shipped(Path("sim/rhs.c.j2"), "hbe_sym.templates", {"hbe_sym.templates.sim": ["*.j2"]})
    assert not _shipped(Path("sim/rhs.c.j2"), "hbe_sym.templates", {"hbe_sym.templates": ["*.j2"]})


def test_templates_and_data_are_package_resources():
    templates = importlib.resources.files("hbe_sym.templates")
    assert isinstance(templates, Path) and templates.resolve() == B.TEMPLATES.resolve()
    assert (templates / "sim.c.j2").is_file() and (templates / "sim" / "rhs.c.j2").is_file()
    data = importlib.resources.files("hbe_sym") / "data"
    from hbe_sym.body.strength import STRENGTH_CSV
    from hbe_sym.body.subject import DATA_DIR
    from hbe_sym.control.motions import MOTIONS_DIR, motion_names
    assert DATA_DIR == data and STRENGTH_CSV == data / "joint_strength.csv" and MOTIONS_DIR == data / "motions"
    assert {"squat", "step", "jump_kick"} <= set(motion_names())


@pytest.mark.parametrize("state", ["empty", "missing"])
def test_a_build_without_templates_is_refused(tmp_path, monkeypatch, state):
    folder = tmp_path / "templates"
    if state == "empty":
        (folder / "sim").mkdir(parents=True)
        (folder / "__init__.py").write_text("")
    monkeypatch.setattr(B, "TEMPLATES", folder)
    m = examples.pendulum()
    with pytest.raises(BuildError, match=r"no C templates found.*" + str(folder).replace("\\", "\\\\")) as e:
        build_key(m)
    assert ("is empty" if state == "empty" else "does not exist") in str(e.value)
    # the build stops there, before anything is generated or cached
    with pytest.raises(BuildError, match="no C templates found"):
        build_library(m, cache=tmp_path / "cache")
    assert not any((tmp_path / "cache").glob("pendulum*"))


def test_the_key_does_not_depend_on_where_the_templates_live(tmp_path, monkeypatch):
    """``templates/`` beside the package (a checkout) and ``hbe_sym/templates/`` inside it (a
    wheel) give the same key; a template of different content does not."""
    m = examples.pendulum()
    key = build_key(m)[0]
    # a wheel's layout: the generator's sources and the templates under site-packages/hbe_sym
    pkg = tmp_path / "site-packages" / "hbe_sym"
    for f in B.generator_sources():
        rel = f.relative_to(B.TEMPLATES.parent if f.is_relative_to(B.TEMPLATES) else PKG.parent)
        dest = pkg.parent / rel if rel.parts[0] == "hbe_sym" else pkg / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(f, dest)
    inside = pkg / "templates"
    monkeypatch.setattr(B, "PACKAGE", pkg)
    monkeypatch.setattr(B, "TEMPLATES", inside)
    assert build_key(m)[0] == key
    # the templates alone moved (a checkout in another folder) keep it too
    elsewhere = tmp_path / "checkout" / "templates"
    shutil.copytree(inside, elsewhere)
    monkeypatch.setattr(B, "TEMPLATES", elsewhere)
    assert build_key(m)[0] == key
    monkeypatch.setattr(B, "TEMPLATES", inside)
    (inside / "crba.c.j2").write_text((inside / "crba.c.j2").read_text() + "\n")
    assert build_key(m)[0] != key


def test_a_checkout_without_the_mapping_finds_its_templates(monkeypatch):
    """An editable install made before ``hbe_sym.templates`` was mapped (or a checkout imported
    from its folder without installing) has no such package: the build falls back to the
    checkout's ``templates/``."""
    def no_package(name):
        raise ModuleNotFoundError(f"No module named {name!r}")
    monkeypatch.setattr(importlib.resources, "files", no_package)
    assert B._find_templates() == PKG.parent / "templates"
    assert B._find_templates().joinpath("sim.c.j2").is_file()
