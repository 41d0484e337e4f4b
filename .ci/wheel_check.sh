#!/usr/bin/env bash
# CI: the package as a user gets it. Build the sdist and, from it, the wheel; check that the wheel
# holds every file of the source tree it should; install it with its dependencies into a fresh
# virtual environment; from a folder that is not the repository, run a short ejection with
# `hbe run` (this compiles the full body once, from the wheel's own templates, into the default
# cache of an installed package) and load the shipped "squat"; the numbers must equal the
# checkout's (same build key, same movement, same compiled dynamics).
# Run by .ci/run after the tests, in the checkout's environment (whose full-body build the tests
# made, so the checkout's side of the comparison is a cache hit). Usage: .ci/wheel_check.sh
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d "${TMPDIR:-/tmp}/hbe-wheel-check.XXXXXX")"
trap 'rm -rf "$work"' EXIT
probe="$repo/.ci/wheel_probe.py"
t0=$SECONDS

quiet() {  # run a step with its output in a log, shown only when it fails
    local log="$work/$1.log"; shift
    "$@" >"$log" 2>&1 || { echo "failed: $*" >&2; tail -n 40 "$log" >&2; exit 1; }
}
quiet pip-build python -m pip install build
# the sdist, and the wheel from it; from another folder (the repository's build.py would
# shadow the `build` package)
(cd "$work" && quiet build python -m build --outdir "$work/dist" "$repo")
wheel=("$work"/dist/hbe_sym-*.whl)
python "$probe" contents "${wheel[0]}" "$repo"

# the checkout's figures, from its editable install
(cd "$work" && python "$probe" figures "$work/checkout.json")

# a fresh environment with the wheel and its dependencies, used from an empty folder with an
# empty home (so the build goes to the installed package's default cache, ~/.cache/hbe_sym)
python -m venv "$work/venv"
quiet pip-upgrade "$work/venv/bin/python" -m pip install --upgrade pip
quiet pip-wheel "$work/venv/bin/python" -m pip install "${wheel[0]}"
mkdir -p "$work/home" "$work/user"
cd "$work/user"
export HOME="$work/home" MPLBACKEND=Agg
unset HBE_SYM_CACHE
"$work/venv/bin/hbe" run --list >/dev/null
"$work/venv/bin/hbe" run ejection --duration 0.02 --run-time 0.02 --no-progress --out "$work/user/eject"
for f in result.npz report.json report.html; do
    test -s "$work/user/eject/$f" || { echo "hbe run wrote no $f" >&2; exit 1; }
done
"$work/venv/bin/python" "$probe" figures "$work/wheel.json"
"$work/venv/bin/python" "$probe" compare "$work/checkout.json" "$work/wheel.json" "$repo"
echo "wheel check passed in $((SECONDS - t0)) s"
