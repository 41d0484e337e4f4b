"""The hbe command and build.py."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hbe_sym.body import examples
from hbe_sym.body.tomlio import save_tree
from hbe_sym.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_info_and_export(tmp_path, capsys):
    tree = save_tree(examples.planar_leg(), tmp_path / "leg.toml")
    assert main(["info", str(tree)]) == 0
    out = capsys.readouterr().out
    assert "knee" in out and "shank" in out
    urdf, mjcf = tmp_path / "leg.urdf", tmp_path / "leg.xml"
    assert main(["export", str(tree), "--urdf", str(urdf), "--mjcf", str(mjcf)]) == 0
    assert "knee_ry" in urdf.read_text() and "<mujoco" in mjcf.read_text()
    # existing files are not replaced without --overwrite
    with pytest.raises(FileExistsError):
        main(["export", str(tree), "--urdf", str(urdf)])
    assert main(["export", str(tree), "--urdf", str(urdf), "--overwrite"]) == 0


def test_inspect_dispatch(capsys):
    assert main(["inspect", "--model", "pendulum", "--what", "lagrangian"]) == 0
    assert "cos" in capsys.readouterr().out


def test_build_script_checks_a_tree(tmp_path):
    tree = save_tree(examples.two_link_arm(), tmp_path / "arm.toml")
    env = {"HBE_SYM_CACHE": str(tmp_path / "cache"), "PATH": "/usr/bin:/bin"}
    res = subprocess.run([sys.executable, str(ROOT / "build.py"), str(tree), "--check"], capture_output=True,
                         text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "nq = nv = 4" in res.stdout and "max relative error" in res.stdout
    assert (tmp_path / "cache").is_dir()


def test_conflicting_arguments():
    with pytest.raises(SystemExit, match="either a file"):
        main(["info", "x.toml", "--height", "1.8"])
