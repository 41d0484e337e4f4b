"""The 3D viewer (hbe_sym.viewer, docs/viewer.md): the placements it animates are the compiled
kinematics', its capsules hold the subject's contact spheres, the page carries the run's numbers
and names no URL, a model that is not the run's is refused, and in a real browser (headless
Chromium, every request observed and the network blocked) a jump-kick's page draws the body at
two times, differently, without a single network request."""

from __future__ import annotations

import base64
import io
import json
import os
import re

import numpy as np
import pytest

from hbe_sym import cli
from hbe_sym.body.charts import rotation
from hbe_sym.body.subject import Subject
from hbe_sym.sim import Environment, Simulator
from hbe_sym.sim.environment import contact_sites
from hbe_sym.viewer import ViewerError, body_placements, segments, write_view
from hbe_sym.viewer.scene import _joint_rotation, _record_sequences

from _browser import Browser, chromium  # noqa: E402


def _page_parts(text: str) -> tuple:
    """(data JSON, decoded command messages) of a viewer page."""
    import umsgpack

    data = json.loads(re.search(r'id="hbe-view-data">(.*?)</script>', text, re.S).group(1).replace("<\\/", "</"))
    block = re.search(r'id="hbe-view-commands">(.*?)</script>', text, re.S).group(1)
    msgs = [umsgpack.unpackb(base64.b64decode(b)) for b in block.split()]
    return data, msgs


def _f32(ext) -> np.ndarray:
    assert ext.type == 0x17
    return np.frombuffer(ext.data, dtype="<f4")


def _urls(text: str) -> list:
    """The URLs a page names, less two that are no address: the XML namespace names three.js
    passes to createElementNS, and the template of meshcat's Viewer.connect (the page's own host,
    a websocket server's; the page never connects: the driver has no connect call)."""
    assert "viewer.connect(" not in text
    return [u for u in re.findall(r"(?:https?|wss?|ftp)://[^\s\"'<>)]*", text)
            if not u.startswith("http://www.w3.org/") and u != "ws://${location.host}`"]


# -- kinematics and geometry ------------------------------------------------------------------------

def test_rotations_of_every_chart_are_the_models():
    rng = np.random.default_rng(3)
    angles = rng.uniform(-3, 3, size=(20, 3))
    for seq in ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx"):
        mine = _joint_rotation(seq, angles)
        for k in range(len(angles)):
            np.testing.assert_allclose(mine[k], rotation(seq, angles[k]), atol=1e-14)


@pytest.mark.parametrize("name", ["tree_mixed", "tree_all", "planar_leg"])
def test_placements_are_the_compiled_forward_kinematics(compiled_small, name):
    cm = compiled_small[name]
    q = np.random.default_rng(0).uniform(-1.5, 1.5, size=(25, cm.nq))
    np.testing.assert_allclose(body_placements(cm.model, q), cm.forward_kinematics(q), atol=1e-12)


def test_full_body_placements_in_either_chart(full_body):
    m = full_body.model
    q = np.random.default_rng(1).uniform(-0.4, 0.4, size=(8, m.nq))
    np.testing.assert_allclose(body_placements(m, q), full_body.forward_kinematics(q), atol=1e-12)
    # a record in a joint's second chart is drawn with that chart's rotation
    j = next(i for i, s in enumerate(m.joint_sequence_alt) if s)
    name, seq, alt = m.joint_names[j], m.joint_sequence[j], m.joint_sequence_alt[j]
    fake = type("R", (), {})()
    fake.info = {"charts": {"joints": [name], "coordinate": [int(m.joint_qadr[j]) + 3], "sequence": [seq],
                            "sequence_alt": [alt]}}
    fake.charts = np.array([[0], [1], [0], [1], [1], [0], [0], [1]])
    seqs = _record_sequences(m, fake, 8)
    assert list(seqs[j]) == [seq, alt, seq, alt, alt, seq, seq, alt]
    X = body_placements(m, q, fake)
    o = int(m.joint_qadr[j]) + 3
    for k in range(8):
        A = rotation(seqs[j][k], q[k, o:o + 3])
        par = int(m.body_parent[j])
        want = (np.eye(3) if par < 0 else X[k, par, :3, :3]) @ m.joint_rot[j] @ A
        np.testing.assert_allclose(X[k, j, :3, :3], want, atol=1e-12)


def test_capsules_hold_the_subject(full_body):
    m = full_body.model
    sites = contact_sites(m)
    segs = segments(m, sites)
    drawn = {s.body for s in segs}
    assert drawn == set(range(m.nbody)), [m.body_names[i] for i in set(range(m.nbody)) - drawn]
    # each limb capsule holds the centres of its body's contact spheres
    for s in segs:
        body = m.body_names[s.body]
        if not body.startswith(("thigh", "shank", "upper_arm", "forearm", "head")):
            continue
        u = (s.end - s.start) / np.linalg.norm(s.end - s.start)
        for n, (b, p, r) in sites.items():
            if b == body:
                along = np.clip((p - s.start) @ u, 0, np.linalg.norm(s.end - s.start))
                assert np.linalg.norm(p - s.start - along * u) + r <= max(s.radii) + 1e-12, (body, n)
    # the torso's slices are wider (y) than deep (x), as their inertia says
    for s in segs:
        if m.body_names[s.body] == "L3":
            wide = s.radii[int(np.argmax(np.abs(s.axes[:, 1])))]
            deep = s.radii[int(np.argmax(np.abs(s.axes[:, 0])))]
            assert wide > deep > 0.05
    # the thigh runs from the hip to the knee
    thigh = next(s for s in segs if m.body_names[s.body] == "thigh_l")
    np.testing.assert_allclose(thigh.end, m.joint_pos[m.body_id("shank_l")])


# -- the page ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def leg_run(compiled_small):
    cm = compiled_small["planar_leg"]
    r = Simulator(cm, integrator="rk4", dt=1e-3).run(0.5, q0=np.array([0.6, 0.0, -0.4, 0.2]), record_every=0.01,
                                                     environment=Environment.none())
    return cm, r


def test_page_carries_the_run_and_names_no_url(leg_run, tmp_path):
    cm, r = leg_run
    page = write_view(r, cm, tmp_path / "leg.html", title="leg")
    text = page.read_text()
    assert _urls(text) == []
    assert "MeshCat.Viewer" in text and len(text) > 500_000          # the client is inlined
    data, msgs = _page_parts(text)
    assert data["records"] == len(r) and data["t0"] == r.t[0] and data["bodies"] == list(cm.model.body_names)
    anim = [m for m in msgs if m["type"] == "set_animation"]
    assert len(anim) == 1
    clips = {a["path"]: a["clip"] for a in anim[0]["animations"]}
    X = cm.forward_kinematics(r.q)
    for b, name in enumerate(cm.model.body_names):
        tracks = {t["name"]: t for t in clips[f"/meshcat/body/{name}"]["tracks"]}
        np.testing.assert_allclose(_f32(tracks[".position"]["times"]), r.t - r.t[0], atol=1e-6)
        np.testing.assert_allclose(_f32(tracks[".position"]["values"]).reshape(-1, 3), X[:, b, :3, 3], atol=1e-6)
        # the quaternions turn the body as the placements do
        from scipy.spatial.transform import Rotation

        quat = _f32(tracks[".quaternion"]["values"]).reshape(-1, 4)
        np.testing.assert_allclose(Rotation.from_quat(quat).as_matrix(), X[:, b, :3, :3], atol=2e-6)
    # every body has its capsules
    objs = [m["path"] for m in msgs if m["type"] == "set_object"]
    for name in cm.model.body_names:
        assert any(p.startswith(f"/meshcat/body/{name}/seg") for p in objs)
    # Result.view writes the same page
    assert r.view(tmp_path / "again.html", model=cm).is_file()


def test_a_model_that_is_not_the_runs_is_refused(leg_run, jump_kick, tmp_path):
    cm, r = leg_run
    with pytest.raises(ViewerError, match="coordinates"):
        write_view(r, None, tmp_path / "x.html")
    with pytest.raises(ViewerError, match="does not match the run"):
        write_view(jump_kick, Subject(height=1.90, mass=90.0), tmp_path / "x.html")
    with pytest.raises(ViewerError, match="force_scale"):
        write_view(r, cm, tmp_path / "x.html", force_scale=-1.0)
    with pytest.raises(ViewerError, match="every"):
        write_view(r, cm, tmp_path / "x.html", every=0)
    assert not (tmp_path / "x.html").exists()


# -- the jump-kick in a browser ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def jump_kick(full_body):
    """A short, coarsely recorded full-body jump-kick (the README's tracking run): crouching by 0.45 s."""
    from hbe_sym.control import SpinalReflexes, Tracking, load_motion
    from hbe_sym.sim import settled_on_ground

    q0 = settled_on_ground(full_body, passive=True)
    ref, sel = load_motion("jump_kick", full_body.model, q0=q0, coordinates="rotations")
    return Simulator(full_body, integrator="implicit", dt=1e-4).run(
        0.5, q0=q0, record_every=0.025, tracking=Tracking.critically_damped(sel, ref, omega=30.0),
        reflexes=SpinalReflexes())


def test_the_run_describes_what_the_body_touched(jump_kick):
    env = jump_kick.info["environment"]
    assert [p["name"] for p in env["planes"]] == ["ground"]
    np.testing.assert_allclose(env["planes"][0]["normal"], [0, 0, 1])
    assert set(env["points"]) == set(jump_kick.point_names)
    assert env["points"]["l.heel"][0] == "foot_l"


def _png(data: bytes) -> np.ndarray:
    from matplotlib import image

    return image.imread(io.BytesIO(data), format="png")[..., :3]


@pytest.mark.slow
def test_jump_kick_in_a_browser(jump_kick, full_body, tmp_path):
    binary = chromium()
    if binary is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs Debian's chromium)")
        pytest.skip("no chromium on this machine (apt-get install -y chromium)")
    page = write_view(jump_kick, full_body, tmp_path / "view.html", title="jump-kick", play=False)
    assert _urls(page.read_text()) == []
    url = page.resolve().as_uri()
    with Browser(binary, width=640, height=480) as b:
        shots = {}
        for key, frag in (("stand", "t=0.05"), ("crouch", "t=0.45"), ("empty", "t=0.05&hide=body,forces")):
            b.open("about:blank", ready="document.URL === 'about:blank'")
            b.open(f"{url}#{frag}")
            shown = b.evaluate("hbeViewer.animator.time")
            shots[key] = _png(b.screenshot())
            if key != "empty":
                assert shown == pytest.approx(float(frag[2:]) - jump_kick.t[0], abs=1e-9)
        requests, console = b.nonlocal_requests(), list(b.console)
        local = list(b.requests)
    assert requests == [], f"the page asked the network for {requests}"
    assert any(u.startswith("file:") for u in local) and all(u.startswith(("file:", "data:")) for u in local), local
    assert not [c for c in console if c.startswith("exception")], console
    # the body is drawn: where it stands the picture differs from the same scene without it
    body = np.abs(shots["stand"] - shots["empty"]).sum(axis=2) > 0.1
    frac = body.mean()
    assert 0.01 < frac < 0.5, f"the body covers {frac:.3%} of the picture"
    rows, cols = np.nonzero(body)
    # ... around the middle of the picture, where the camera looks
    assert 0.25 < cols.mean() / body.shape[1] < 0.75 and 0.2 < rows.mean() / body.shape[0] < 0.8
    # ... in the body's colour (skin tone: red over green over blue)
    px = shots["stand"][body]
    assert np.mean((px[:, 0] > px[:, 1]) & (px[:, 1] > px[:, 2])) > 0.5
    # standing and crouching are different pictures
    moved = (np.abs(shots["stand"] - shots["crouch"]).sum(axis=2) > 0.1).mean()
    assert moved > 0.005, f"the two times differ in {moved:.3%} of the pixels"


def test_hbe_view_command(jump_kick, tmp_path, capsys):
    src = tmp_path / "jk.npz"
    jump_kick.save(src)
    out = tmp_path / "page.html"
    assert cli.main(["view", str(src), "--out", str(out), "--every", "2"]) == 0
    assert f"viewer: {out}" in capsys.readouterr().out
    data, _ = _page_parts(out.read_text())
    assert data["records"] == (len(jump_kick) + 1) // 2 and data["planes"] == 1 and data["arrows"] > 0
    # an existing page is kept unless asked
    assert cli.main(["view", str(src), "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert cli.main(["view", str(src), "--out", str(out), "--overwrite"]) == 0
    # the default page lands beside the result; a wrong subject is named
    assert cli.main(["view", str(src)]) == 0 and (tmp_path / "view.html").is_file()
    assert cli.main(["view", str(src), "--out", str(tmp_path / "o.html"), "--height", "1.9"]) == 2
    assert "does not match the run" in capsys.readouterr().err
    assert cli.main(["view", str(tmp_path / "missing.npz")]) == 2
