"""The checks of .ci/wheel_check.sh (run there; see it for the order).

``contents WHEEL REPO``
    the wheel holds every tracked file of ``hbe_sym/`` and of ``templates/`` (as
    ``hbe_sym/templates/``) and the compiled helper.
``figures OUT.json``
    what the hbe_sym this interpreter imports holds and computes: where it and its templates
    are, the default subject's build key, the shipped movements, the "squat" reference
    (``load_motion``), and the default body's forward dynamics at the standing pose (built or
    loaded from the cache).
``compare CHECKOUT.json WHEEL.json REPO``
    the wheel's figures come from the installed package (not the checkout) and equal the
    checkout's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

#: files beside the sources that a build makes (git-ignored), not shipped from the tree
BUILD_OUTPUTS = (".pyc", ".so", ".o")


def _tracked(repo: Path, folder: str) -> list[str]:
    """The files of ``folder`` under version control (every file of it outside git)."""
    try:
        out = subprocess.run(["git", "-C", str(repo), "ls-files", "--", folder], capture_output=True,
                             text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        out = [p.relative_to(repo).as_posix() for p in (repo / folder).rglob("*")
               if p.is_file() and "__pycache__" not in p.parts]
    return [f for f in out if not f.endswith(BUILD_OUTPUTS)]


def contents(wheel: str, repo: str) -> None:
    repo_path = Path(repo)
    names = set(zipfile.ZipFile(wheel).namelist())
    want = {*_tracked(repo_path, "hbe_sym"),
            *("hbe_sym/" + f for f in _tracked(repo_path, "templates"))}
    missing = sorted(want - names)
    if missing:
        sys.exit(f"{Path(wheel).name} lacks {len(missing)} file(s) of the source tree: {missing}")
    if not any(n.startswith("hbe_sym/_native") and n.endswith((".so", ".pyd")) for n in names):
        sys.exit(f"{Path(wheel).name} has no compiled hbe_sym._native")
    print(f"{Path(wheel).name}: {len(names)} files, every one of the {len(want)} source files")


def figures(out: str) -> None:
    import numpy as np

    import hbe_sym
    from hbe_sym.body.subject import Subject
    from hbe_sym.codegen import build as B
    from hbe_sym.control import load_motion, motion_names

    subject_model = Subject().model()
    ref, sel = load_motion("squat", subject_model, coordinates="rotations")
    t = np.linspace(-0.1, 2.0, 43)
    model = hbe_sym.build()
    q = model.standing_pose()
    doc = {
        "package": str(Path(hbe_sym.__file__).resolve().parent),
        "templates": str(B.TEMPLATES.resolve()),
        "template_names": sorted(p.relative_to(B.TEMPLATES).as_posix() for p in B.template_files()),
        "key": B.build_key(subject_model)[0],
        "motions": motion_names(),
        "squat": {"coordinates": sel, "m": ref.m, "y": ref(t).tolist(), "dy": ref(t, 1).tolist()},
        "build_folder": str(Path(model.library.path).resolve()),
        "forward_dynamics": model.forward_dynamics(q, np.zeros(model.nv), np.zeros(model.nv)).tolist(),
    }
    Path(out).write_text(json.dumps(doc))


def compare(checkout: str, wheel: str, repo: str) -> None:
    import numpy as np

    a, b = json.loads(Path(checkout).read_text()), json.loads(Path(wheel).read_text())
    repo_path = Path(repo).resolve()
    fail = []
    # the wheel's package and templates, not the checkout's
    pkg = Path(b["package"])
    if repo_path == pkg or repo_path in pkg.parents or "site-packages" not in pkg.parts:
        fail.append(f"the wheel environment imported hbe_sym from {pkg}, not from its site-packages")
    if Path(b["templates"]) != pkg / "templates":
        fail.append(f"the wheel's templates were found at {b['templates']}, not in the package {pkg}")
    home_cache = Path(os.environ.get("HOME", "~")).expanduser() / ".cache" / "hbe_sym"
    if home_cache.resolve() not in Path(b["build_folder"]).parents:
        fail.append(f"the wheel's build is in {b['build_folder']}, not in the default cache {home_cache}")
    for k in ("template_names", "key", "motions"):
        if a[k] != b[k]:
            fail.append(f"{k} differs: checkout {a[k]!r}, wheel {b[k]!r}")
    if a["squat"]["coordinates"] != b["squat"]["coordinates"] or a["squat"]["m"] != b["squat"]["m"]:
        fail.append("the squat's coordinates differ")
    for k in ("y", "dy"):
        if not np.array_equal(np.array(a["squat"][k]), np.array(b["squat"][k])):
            fail.append(f"the squat reference's {k} differs between the checkout and the wheel")
    fa, fb = np.array(a["forward_dynamics"]), np.array(b["forward_dynamics"])
    err = np.max(np.abs(fa - fb)) / max(1.0, np.max(np.abs(fa)))
    if not err <= 1e-12:
        fail.append(f"the wheel's compiled forward dynamics differ from the checkout's by {err:.3g} (relative)")
    if fail:
        sys.exit("wheel check failed:\n  " + "\n  ".join(fail))
    print(f"the wheel's figures equal the checkout's (key {b['key'][:16]}, {len(b['template_names'])} templates, "
          f"motions {b['motions']}, forward dynamics within {err:.1e})")


if __name__ == "__main__":
    cmd, *args = sys.argv[1:] or ["?"]
    {"contents": contents, "figures": figures, "compare": compare}.get(
        cmd, lambda *a: sys.exit(__doc__))(*args)
