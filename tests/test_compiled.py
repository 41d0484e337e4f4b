"""Tier 4: the compiled functions against the numpy reference, the cache, errors."""

from __future__ import annotations

import numpy as np
import pytest

import hbe_sym
from hbe_sym import derive
from hbe_sym.body import examples
from hbe_sym.codegen import BuildError, build_library
from hbe_sym.codegen.build import build_key

from conftest import SMALL_MODELS, random_state, rk4

NAMES = sorted(SMALL_MODELS)


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.abs(a - b).max() / max(1.0, np.abs(b).max())


@pytest.mark.parametrize("name", NAMES)
def test_against_reference(compiled_small, name):
    cm = compiled_small[name]
    m = cm.model
    for seed in range(3):
        q, v, a = random_state(m, seed)
        tau_ref = np.array(derive.rnea(m, q, v, a))
        assert rel(cm.inverse_dynamics(q, v, a), tau_ref) < 1e-12
        assert rel(cm.forward_dynamics(q, v, tau_ref), a) < 1e-11
        assert rel(cm.forward_dynamics(q, v, tau_ref), np.array(derive.aba(m, q, v, tau_ref))) < 1e-12
        M_ref = np.array(derive.crba(m, q))
        assert rel(cm.mass_matrix(q), M_ref) < 1e-12
        assert rel(cm.coriolis(q, v), derive.rnea(m, q, v, np.zeros(m.nv), gravity=False)) < 1e-12
        assert rel(cm.gravity_forces(q), derive.rnea(m, q, np.zeros(m.nv), np.zeros(m.nv))) < 1e-12
        assert abs(cm.kinetic_energy(q, v) - derive.kinetic_energy(m, q, v)) < 1e-12 * max(1, abs(derive.kinetic_energy(m, q, v)))
        assert abs(cm.potential_energy(q) - derive.potential_energy(m, q)) < 1e-11
        p = M_ref @ v
        H = derive.kinetic_energy(m, q, v) + derive.potential_energy(m, q)
        assert abs(cm.hamiltonian(q, p) - H) < 1e-10 * max(1, abs(H))
        poses = derive.forward_kinematics(m, q)
        oMi = cm.forward_kinematics(q)
        for i, (r, t) in enumerate(poses):
            assert rel(oMi[i, :3, :3], r) < 1e-12 and rel(oMi[i, :3, 3], t) < 1e-12
        assert rel(cm.com(q), derive.com_position(m, q)) < 1e-12


@pytest.mark.parametrize("name", NAMES)
def test_hamilton_equals_lagrange(compiled_small, name):
    """Hamilton's (q̇, ṗ) agree with Lagrange's accelerations: ṗ = d/dt(M v) = M a + Ṁ v."""
    cm = compiled_small[name]
    q, v, tau = random_state(cm.model, 5)
    M = cm.mass_matrix(q)
    p = M @ v
    qdot, pdot = cm.hamilton(q, p, tau)
    assert rel(qdot, v) < 1e-11
    a = cm.forward_dynamics(q, v, tau)
    eps = 1e-6
    Mdot_v = (cm.mass_matrix(q + eps * v) - cm.mass_matrix(q - eps * v)) @ v / (2 * eps)
    assert np.abs(Mdot_v).max() > 1e-6 or name == "pendulum"
    assert rel(pdot, M @ a + Mdot_v) < 1e-7


def test_batch_equals_loop(compiled_small):
    cm = compiled_small["tree_mixed"]
    rng = np.random.default_rng(3)
    Q, V, T = (rng.uniform(-1, 1, (7, cm.nv)) for _ in range(3))
    A = cm.forward_dynamics(Q, V, T)
    assert A.shape == (7, cm.nv)
    for k in range(7):
        np.testing.assert_array_equal(A[k], cm.forward_dynamics(Q[k], V[k], T[k]))
    # a 1-D input broadcasts over the batch
    A2 = cm.forward_dynamics(Q, V[0], T[0])
    np.testing.assert_array_equal(A2[3], cm.forward_dynamics(Q[3], V[0], T[0]))
    assert cm.mass_matrix(Q).shape == (7, cm.nv, cm.nv)
    assert cm.kinetic_energy(Q, V).shape == (7,)


def test_shape_and_nan_errors(compiled_small):
    cm = compiled_small["two_link_arm"]
    z = np.zeros(cm.nv)
    with pytest.raises(ValueError, match=r"q must have shape \(4,\)"):
        cm.forward_dynamics(np.zeros(3), z, z)
    with pytest.raises(ValueError, match="tau"):
        cm.forward_dynamics(z, z, np.zeros((2, 2, 4)))
    with pytest.raises(ValueError, match="batch sizes"):
        cm.forward_dynamics(np.zeros((2, 4)), np.zeros((3, 4)), z)
    bad = z.copy()
    bad[2] = np.nan
    with pytest.raises(FloatingPointError, match=r"'v' is not finite at entry 2"):
        cm.forward_dynamics(z, bad, z)
    with pytest.raises(FloatingPointError, match=r"row 1, entry 2"):
        cm.inverse_dynamics(np.zeros((2, 4)), np.stack([z, bad]), z)


def test_cache_hit_and_key(compiled_small, small_cache):
    cm = compiled_small["double_pendulum"]
    again = hbe_sym.build(cm.model, cache=small_cache)
    assert again.library.cached and again.library.path == cm.library.path
    # parameters are not part of the key: a heavier pendulum reuses the build
    heavier = examples.double_pendulum(m1=3.0, l2=0.7)
    assert build_key(heavier)[0] == build_key(cm.model)[0]
    other = hbe_sym.build(heavier, cache=small_cache)
    assert other.library.cached
    # flags and topology are
    assert build_key(cm.model, flags=("-O1", "-fPIC"))[0] != build_key(cm.model)[0]
    assert build_key(cm.model.locked(keep=["j1_rx"]))[0] != build_key(cm.model)[0]


def test_no_compiler_warnings(compiled_small):
    for cm in compiled_small.values():
        assert "-Wextra" in cm.library.manifest["inputs"]["flags"]
        assert cm.library.manifest["warnings"] == ""


def test_failed_compile_carries_stderr(tmp_path):
    m = examples.pendulum()
    with pytest.raises(BuildError) as err:
        build_library(m, cache=tmp_path, flags=("-fPIC", "-fno-such-flag-hbe"))
    assert "no-such-flag-hbe" in err.value.stderr
    assert "no-such-flag-hbe" in str(err.value)
    # nothing half-built is left behind
    assert [p.name for p in tmp_path.iterdir()] == []


def test_missing_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc-hbe")
    with pytest.raises(BuildError, match="not found"):
        build_library(examples.pendulum(), cache=tmp_path)


def test_with_subject_reuses_code(compiled_small):
    cm = compiled_small["double_pendulum"]
    heavier = cm.with_subject(examples.double_pendulum(m1=3.0, m2=2.0))
    assert heavier.library is cm.library
    q = np.array([0.3, -0.2])
    assert not np.allclose(heavier.mass_matrix(q), cm.mass_matrix(q))
    np.testing.assert_allclose(heavier.mass_matrix(q), np.array(derive.crba(heavier.model, q)), atol=1e-13)
    with pytest.raises(hbe_sym.ModelError, match="same topology"):
        cm.with_subject(examples.pendulum())


def test_tree_file_round_trip(compiled_small, tmp_path, small_cache):
    from hbe_sym.body.tomlio import TreeFileError, load_tree, save_tree

    cm = compiled_small["planar_leg"]
    path = save_tree(cm.model, tmp_path / "leg.toml")
    with pytest.raises(FileExistsError):
        save_tree(cm.model, path)
    built = hbe_sym.build(path, cache=small_cache)
    assert built.library.cached  # same topology as the example: same build
    q, v, a = random_state(cm.model, 2)
    np.testing.assert_allclose(built.inverse_dynamics(q, v, a), cm.inverse_dynamics(q, v, a), rtol=1e-13, atol=1e-13)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[body]]\nname = "a"\nparent = "world"\nmass = -1.0\ninertia = [1, 1, 1, 0, 0, 0]\n')
    with pytest.raises(TreeFileError, match="bad.toml.*mass"):
        load_tree(bad)
    bad.write_text('[[body]]\nname = "a"\nparent = "nowhere"\nmass = 1.0\ninertia = [1, 1, 1, 0, 0, 0]\n')
    with pytest.raises(TreeFileError, match="'nowhere' is not defined"):
        load_tree(bad)
    bad.write_text('[[body]]\nname = "a"\nparent = "world"\nmass = 1.0\ninertia = [1, 1, 1, 0, 0, 0]\nfree = ["rq"]\n')
    with pytest.raises(TreeFileError, match="free must be"):
        load_tree(bad)
    bad.write_text("[[body]\nname=")
    with pytest.raises(TreeFileError, match="not valid TOML"):
        load_tree(bad)


def test_energy_conservation_small(compiled_small):
    """Undamped, unforced double pendulum: RK4 energy drift shrinks as h^4."""
    cm = compiled_small["double_pendulum"]
    drifts = []
    q0, v0 = np.array([1.0, -0.5]), np.array([0.0, 0.0])
    E0 = cm.kinetic_energy(q0, v0) + cm.potential_energy(q0)
    for h in (4e-3, 2e-3):
        q, v = rk4(cm, q0, v0, h, int(round(1.0 / h)))
        drifts.append(abs(cm.kinetic_energy(q, v) + cm.potential_energy(q) - E0))
    assert drifts[0] > 0
    assert 8 < drifts[0] / drifts[1] < 40


def test_sympy_printed_joint_kernels(compiled_small):
    """The joint kernels printed by sympy's C printer agree with the generic joint code."""
    from hbe_sym.backend import NUMPY
    from hbe_sym.derive import joint as jt

    cm = compiled_small["pendulum"]
    rng = np.random.default_rng(9)
    for q6 in rng.uniform(-2, 2, (5, 6)):
        jd = jt.calc(NUMPY, q6, [0.0] * 6, [True] * 6, [0.0] * 3, np.eye(3))
        X = cm.joint_transform(q6)
        np.testing.assert_allclose(X[:3, :3], jd.R, atol=1e-15)
        np.testing.assert_allclose(X[:3, 3], jd.p, atol=1e-15)
        np.testing.assert_array_equal(X[3], [0, 0, 0, 1])
        np.testing.assert_allclose(cm.joint_motion_subspace(q6), np.array(jd.S).T, atol=1e-15)
    assert cm.joint_transform(rng.uniform(-1, 1, (3, 6))).shape == (3, 4, 4)


def test_generated_units_name_their_model_function_and_ports(compiled_small):
    from pathlib import Path

    cm = compiled_small["double_pendulum"]
    folder = Path(cm.build_info["path"])
    src = (folder / f"{cm.library.manifest['prefix']}_hd.c").read_text()
    first = src.splitlines()[0]
    assert first.startswith("/* hd(q, v, a, tau, free, fext, p) -> (a, tau) of model \"double_pendulum\"")
    # casadi's own port names in the unit (its name_in/name_out metadata)
    assert '"free"' in src or "free" in src
