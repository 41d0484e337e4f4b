"""The ``hbe`` command.

    hbe build [SUBJECT.toml | --height H --mass M --sex S] [--force] [--check]
    hbe inspect [--model NAME|FILE] [--chain J1,J2] [--what ...] [--latex]
    hbe export (--urdf PATH | --mjcf PATH) [SUBJECT.toml] [--overwrite]
    hbe info [SUBJECT.toml]
    hbe run --list
    hbe run SCENARIO [--subject FILE | --height H --mass M --sex S] [--OPTION VALUE ...] --out DIR [--overwrite]
    hbe population SCENARIO --subjects TABLE.csv --out RESULTS.csv [--workers N | --serial] [--OPTION VALUE ...]
    hbe report DIR
    hbe export-result (DIR | result.npz) --format csv|sto|mot [--what Q ...] [--out DIR] [--subject FILE] [--overwrite]
    hbe mocap TRIAL.c3d|.trc --static STATIC.c3d|.trc [--grf GRF.mot] [--markers MAP.toml] [--height H --mass M
              --sex S] [--cutoff HZ|residual] [--rotation y_up|z_up] --out DIR [--overwrite]
"""

from __future__ import annotations

import argparse
import inspect
import re
import sys
import time
from pathlib import Path

import numpy as np


def _subject_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", nargs="?", help="a subject or tree .toml file (default: the default subject)")
    p.add_argument("--height", type=float, help="subject height, m")
    p.add_argument("--mass", type=float, help="subject mass, kg")
    p.add_argument("--sex", choices=("male", "female"))


def _source(args):
    if args.source and any(x is not None for x in (args.height, args.mass, args.sex)):
        raise SystemExit("hbe: give either a file or --height/--mass/--sex, not both")
    if args.source:
        return args.source
    if any(x is not None for x in (args.height, args.mass, args.sex)):
        from .body.subject import Subject

        kw = {k: getattr(args, k) for k in ("height", "mass", "sex") if getattr(args, k) is not None}
        return Subject(**kw)
    return None


def self_check(cm, n: int = 3, seed: int = 0) -> dict:
    """Compare the compiled model with the numpy reference at random states (max relative errors)."""
    from . import derive

    rng = np.random.default_rng(seed)
    m = cm.model
    err = {"inverse_dynamics": 0.0, "forward_dynamics": 0.0, "mass_matrix": 0.0}
    for _ in range(n):
        q, v, a = (rng.uniform(-0.3, 0.3, m.nv) for _ in range(3))
        tau = np.array(derive.rnea(m, q, v, a))
        scale = max(1.0, np.abs(tau).max())
        err["inverse_dynamics"] = max(err["inverse_dynamics"], np.abs(cm.inverse_dynamics(q, v, a) - tau).max() / scale)
        a_ref = np.array(derive.aba(m, q, v, tau))
        err["forward_dynamics"] = max(err["forward_dynamics"],
                                      np.abs(cm.forward_dynamics(q, v, tau) - a_ref).max() / max(1.0, np.abs(a_ref).max()))
        M = np.array(derive.crba(m, q))
        err["mass_matrix"] = max(err["mass_matrix"], np.abs(cm.mass_matrix(q) - M).max() / np.abs(M).max())
    return err


def cmd_build(args) -> int:
    import hbe_sym

    t0 = time.perf_counter()
    cm = hbe_sym.build(_source(args), force=args.force, verbose=True)
    wall = time.perf_counter() - t0
    m = cm.model
    info = cm.build_info
    print(f"model      {m.name}: {m.nbody} bodies, nq = nv = {m.nq}, {m.nparam} runtime parameters, "
          f"mass {m.total_mass:.2f} kg")
    if m.subject is not None and hasattr(m.subject, "parameters"):
        print(f"subject    {len(m.subject.parameters)} named parameters")
    t = info["timings"]
    print(f"build      {'cache hit' if info['cached'] else 'built'} in {wall:.2f} s "
          f"(derive {t['derive']:.1f} s, generate {t['generate']:.1f} s, compile {t['compile']:.1f} s when built)")
    print(f"library    {info['path']}")
    q = cm.standing_pose()
    z = np.zeros(m.nv)
    a = cm.forward_dynamics(q, z, z)
    print(f"standing   centre of mass at {np.round(cm.com(q), 4)} m; unsupported, the root accelerates "
          f"{np.round(a[:3], 3)} m/s^2")
    if args.check:
        err = self_check(cm)
        print("check      max relative error vs the numpy reference: "
              + ", ".join(f"{k} {v:.1e}" for k, v in err.items()))
        if max(err.values()) > 1e-9:
            print("hbe: compiled model disagrees with the reference", file=sys.stderr)
            return 1
    return 0


def cmd_export(args) -> int:
    import hbe_sym

    m = hbe_sym.load_model(_source(args))
    from .io.export import to_mjcf, to_urdf

    if args.urdf:
        to_urdf(m, args.urdf, overwrite=args.overwrite)
        print(f"wrote {args.urdf}")
    if args.mjcf:
        to_mjcf(m, args.mjcf, overwrite=args.overwrite)
        print(f"wrote {args.mjcf}")
    if not (args.urdf or args.mjcf):
        print("hbe export: give --urdf PATH and/or --mjcf PATH", file=sys.stderr)
        return 2
    return 0


def cmd_info(args) -> int:
    import hbe_sym

    if args.strength:
        from .body.strength import strength_table
        from .body.subject import Subject

        src = _source(args)
        subject = src if isinstance(src, Subject) else Subject() if src is None else Subject.from_toml(src)
        print(strength_table(subject).format())
        return 0
    m = hbe_sym.load_model(_source(args))
    print(repr(m))
    for i in range(m.nbody):
        par = int(m.body_parent[i])
        free = "".join("x" if f else "." for f in m.joint_dofmask[i])
        print(f"  {m.body_names[i]:14s} <- {('world' if par < 0 else m.body_names[par]):14s} "
              f"joint {m.joint_names[i]:22s} [{free}] {m.body_mass[i]:8.3f} kg")
    return 0


def _inspect_args(p: argparse.ArgumentParser) -> None:
    from .body.examples import TEXTBOOK
    from .equations import WHAT

    p.add_argument("--model", default=None,
                   help=" | ".join(TEXTBOOK) + " | subject | <path.toml> "
                        "(default: pendulum, or the default subject with --chain)")
    p.add_argument("--chain", default=None, help="comma-separated joints, e.g. hip_r,knee_r")
    p.add_argument("--what", default="all", choices=WHAT + ("all",), help="what to print")
    p.add_argument("--free", default=None,
                   help="free coordinates, e.g. rx,ry (the joint for --what joint; each chain joint)")
    p.add_argument("--sequence", default="xyz",
                   help="rotation sequence of the joint for --what joint (a permutation of xyz, e.g. yxz)")
    p.add_argument("--latex", action="store_true", help="print LaTeX instead of text")
    p.add_argument("--symbolic-params", action="store_true", help="masses, lengths, g as symbols")
    p.add_argument("--no-simplify", action="store_true", help="skip trigsimp (faster for 3+ DOF)")


def cmd_inspect(args) -> int:
    """``hbe inspect``: print equations. Returns the exit status (0 ok, 2 bad input)."""
    from .body.examples import EXAMPLES, TEXTBOOK
    from .body.model import ModelError
    from .equations import equations, joint, load

    free = None if args.free is None else tuple(f.strip() for f in args.free.split(",") if f.strip())
    try:
        if args.what == "joint":
            j = joint(free or ("rx", "ry", "rz"), sequence=args.sequence)
            print(j.latex() if args.latex else str(j))
            return 0
        if args.model in TEXTBOOK:
            model = EXAMPLES[args.model]()
        elif args.model is None and args.chain is None:
            model = EXAMPLES["pendulum"]()
        elif args.model in (None, "subject", "default"):
            model = load(None)
        else:
            model = load(args.model)
        if args.chain:
            model = model.chained(args.chain, free if free is not None else ("rx", "ry", "rz"))
        elif free is not None:
            keep = [c for c in model.coordinate_names if c.rsplit("_", 1)[1] in free]
            model = model.locked(keep=keep)
        eq = equations(model, simplify=not args.no_simplify, symbolic_params=args.symbolic_params)
        print(eq.latex(args.what) if args.latex else eq.text(args.what))
        return 0
    except (ModelError, ValueError, KeyError, FileNotFoundError, ImportError) as e:
        print(f"hbe inspect: error: {e}", file=sys.stderr)
        return 2


# -- hbe run / hbe report -------------------------------------------------------------------------
#: scenario options the command line does not offer (set by the command itself)
_RUN_HIDDEN = ("model", "progress")
#: options whose value may also be a (t, a) table in a CSV file
_TABLE_OPTIONS = ("shape", "pulse")


def _scenario_options(fn) -> dict:
    """{option: default} of a scenario function, in signature order."""
    sig = inspect.signature(fn)
    return {k: p.default for k, p in sig.parameters.items() if k not in _RUN_HIDDEN and p.default is not p.empty}


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _table_value(text: str):
    # a pulse given as a CSV file of (t, a) rows (a header line is allowed)
    if not text.lower().endswith(".csv"):
        return text
    path = Path(text)
    if not path.is_file():
        raise SystemExit(f"hbe run: pulse table {text}: no such file")
    try:
        tab = np.genfromtxt(path, delimiter=",", skip_header=0)
        if np.isnan(tab[0]).all():
            tab = tab[1:]
    except ValueError as e:
        raise SystemExit(f"hbe run: pulse table {text}: {e}") from None
    if tab.ndim != 2 or tab.shape[1] != 2:
        raise SystemExit(f"hbe run: pulse table {text}: need two columns t_s, acceleration_m_s2; got shape {tab.shape}")
    return tab[:, 0], tab[:, 1]


def _first_sentence(fn) -> str:
    doc = " ".join((fn.__doc__ or "").replace("``", "").split())
    return re.split(r"\.\s", doc + " ", maxsplit=1)[0].strip().rstrip(".")


def _add_scenario_parser(sub, name: str, fn) -> None:
    doc = " ".join((fn.__doc__ or "").replace("``", "").strip().split("\n\n")[0].split())
    p = sub.add_parser(name, help=_first_sentence(fn), description=doc)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--subject", help="a subject or tree .toml file (default: the default subject)")
    g.add_argument("--height", type=float, help="subject height, m")
    p.add_argument("--mass", type=float, help="subject mass, kg")
    p.add_argument("--sex", choices=("male", "female"))
    p.add_argument("--out", required=True, help="folder for result.npz, report.json, report.html, figures/")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an earlier run in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _scenario_option_args(p, fn)
    p.set_defaults(func=cmd_run, scenario=name)


def _scenario_option_args(p: argparse.ArgumentParser, fn) -> None:
    opts = p.add_argument_group("scenario options")
    for k, d in _scenario_options(fn).items():
        if isinstance(d, bool):
            opts.add_argument(_flag(k), dest=k, default=d, action=argparse.BooleanOptionalAction,
                              help=f"(default: {d})")
        elif isinstance(d, (int, float)):
            opts.add_argument(_flag(k), dest=k, type=float, default=d, help=f"(default: {d:g})")
        else:
            extra = " or a CSV file of t_s,acceleration_m_s2 rows" if k in _TABLE_OPTIONS else ""
            opts.add_argument(_flag(k), dest=k, default=d, help=f"(default: {d}){extra}")


def _add_population_parser(sub, name: str, fn) -> None:
    p = sub.add_parser(name, help=_first_sentence(fn),
                       description=f"The {name} scenario for every subject of a table, one row of figures each "
                                   f"(docs/population.md). {_first_sentence(fn)}.")
    p.add_argument("--subjects", required=True,
                   help="CSV of subjects: height (m), mass (kg), sex, an optional label, and Subject parameter "
                        "names as override columns")
    p.add_argument("--out", required=True, help="the results CSV: one row per subject")
    p.add_argument("--summary", help="also write the summary CSV (mean, sd, 5/50/95 %%, bootstrap CI of the mean)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, help="worker processes of the local Dask cluster (default: one per core)")
    g.add_argument("--serial", action="store_true", help="run in this process, one subject after another")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _scenario_option_args(p, fn)
    p.set_defaults(func=cmd_population, scenario=name)


def cmd_population(args) -> int:
    from . import population
    from .scenarios import SCENARIOS

    outs = [Path(args.out)] + ([Path(args.summary)] if args.summary else [])
    for path in outs:
        if path.exists() and not args.overwrite:
            print(f"hbe population: {path} exists; pass --overwrite to replace it", file=sys.stderr)
            return 2
    fn, _ = SCENARIOS[args.scenario]
    kw = {k: getattr(args, k) for k in _scenario_options(fn)}
    for k in _TABLE_OPTIONS:
        if isinstance(kw.get(k), str):
            kw[k] = _table_value(kw[k])
    client = "serial" if args.serial else None
    t0 = time.perf_counter()
    try:
        df = population.run(args.scenario, args.subjects, client=client, workers=args.workers,
                            progress=not args.no_progress, **kw)
    except ValueError as e:
        print(f"hbe population: {e}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    df.to_csv(args.out)
    ok = int((df["status"] == "ok").sum())
    print(f"{args.scenario}: {len(df)} subjects in {wall:.1f} s, {ok} ok, {len(df) - ok} failed")
    for i, r in df[df["status"] != "ok"].iterrows():
        print(f"  subject {i}: {r['error'][:200]}")
    if args.summary:
        population.summarize(df).to_csv(args.summary)
        print(f"summary: {args.summary}")
    print(f"results: {args.out}")
    return 0 if ok == len(df) else 1


def _list_scenarios() -> str:
    from .scenarios import SCENARIOS

    lines = []
    for name, (fn, _) in SCENARIOS.items():
        lines.append(f"{name}: {_first_sentence(fn)}")
        for k, d in _scenario_options(fn).items():
            lines.append(f"    {_flag(k):18s} default {d}")
    return "\n".join(lines)


def cmd_run(args) -> int:
    import hbe_sym

    from .scenarios import SCENARIOS
    from .sim import SimulationError

    out = Path(args.out)
    from .report import check_free

    # refused before the model is built and the run spent, by the check the writer makes
    try:
        check_free(out, args.overwrite)
    except FileExistsError as e:
        print(f"hbe run: {e}", file=sys.stderr)
        return 2
    if args.subject and any(x is not None for x in (args.mass, args.sex)):
        print("hbe run: give either --subject FILE or --height/--mass/--sex, not both", file=sys.stderr)
        return 2
    src = args.subject
    if src is None and any(x is not None for x in (args.height, args.mass, args.sex)):
        from .body.subject import Subject

        src = Subject(**{k: getattr(args, k) for k in ("height", "mass", "sex") if getattr(args, k) is not None})
    fn, _ = SCENARIOS[args.scenario]
    kw = {k: getattr(args, k) for k in _scenario_options(fn)}
    for k in _TABLE_OPTIONS:
        if isinstance(kw.get(k), str):
            kw[k] = _table_value(kw[k])
    print(f"hbe run {args.scenario}: building the model (cached after the first time)", file=sys.stderr)
    cm = hbe_sym.build(src, verbose=True)
    t0 = time.perf_counter()
    try:
        sr = fn(cm, progress=not args.no_progress, **kw)
        status = 0
    except SimulationError as e:
        # the partial run is kept and reported: which figures could not be computed
        from .scenarios import ScenarioResult

        if e.result is None or len(e.result) < 3:
            print(f"hbe run: {e}", file=sys.stderr)
            return 1
        sr = ScenarioResult(args.scenario, e.result, getattr(e, "report", {"not_computed": {"run": str(e)}}),
                            options=kw)
        print(f"hbe run: the run stopped: {e}; writing what was recorded", file=sys.stderr)
        status = 1
    except ValueError as e:
        print(f"hbe run: {e}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    page = sr.save(out, overwrite=args.overwrite, build=cm.build_info, model=cm)
    from .report import judge

    print(f"{args.scenario}: {sr.result.t[-1]:.3f} s simulated in {wall:.1f} s")
    if "fell" in sr.report:
        # a movement: say first whether the body stayed up
        r = sr.report
        print(f"  fell: {'yes, at %.3f s (%s)' % (r['fell_time'], r['fell_reason']) if r['fell'] else 'no'}")
    for _, label, val, unit, lim, verdict, _src in judge(sr.report):
        limit = "" if lim is None else f"  (limit {f'{lim:.4g} {unit}'.strip()}: {verdict})"
        print(f"  {label:28s} {f'{val:10.4g} {unit}'.rstrip():16s}{limit}")
    for k, c in sr.report.get("checks", {}).items():
        print(f"  check {k:22s} {c['value']:10.4g}        (limit {c['limit']:.3g}: {'pass' if c['passed'] else 'FAILED'})")
        if not c["passed"]:
            status = status or 3
    print(f"viewer: {out / 'view.html'}")
    print(f"report: {page}")
    return status


def cmd_report(args) -> int:
    from .report import ReportError, render
    from .sim.result import ResultFormatError

    try:
        page = render(args.folder)
    except (ReportError, ResultFormatError, FileNotFoundError) as e:
        print(f"hbe report: {e}", file=sys.stderr)
        return 2
    print(f"report: {page}")
    return 0


def _run_folder(src: Path) -> Path | None:
    """``src`` when it is a folder written by hbe run (it holds result.npz), else None (a
    result.npz, or a streamed run's folder, which is the result itself)."""
    return src if src.is_dir() and (src / "result.npz").is_file() else None


def cmd_view(args) -> int:
    from .report import ReportError, load_report
    from .sim import Result
    from .sim.result import ResultFormatError
    from .viewer import ViewerError, write_view

    src = Path(args.result)
    folder = _run_folder(src)
    try:
        res = Result.load(folder / "result.npz" if folder else src)
        subject = _source(args)
        title = None
        if folder is not None and (folder / "report.json").is_file():
            doc = load_report(folder)
            title = f"{doc['scenario']}: HBE-Sym"
            # the subject the run used, as its report names it (unless given here)
            s = doc.get("subject", {})
            if subject is None and {"height", "mass_kg", "sex"} <= set(s):
                from .body.subject import Subject

                subject = Subject(height=s["height"], mass=s["mass_kg"], sex=s["sex"])
        if args.out:
            out = Path(args.out)
        else:
            out = (src if src.is_dir() else src.parent) / "view.html"
        if out.exists() and not args.overwrite and not (folder is not None and args.out is None):
            print(f"hbe view: {out} exists; pass --overwrite or choose --out", file=sys.stderr)
            return 2
        page = write_view(res, subject, out, title=title, every=args.every, force_scale=args.force_scale)
    except (ResultFormatError, ReportError, ViewerError, FileNotFoundError) as e:
        print(f"hbe view: {e}", file=sys.stderr)
        return 2
    print(f"viewer: {page}")
    return 0


def cmd_export_result(args) -> int:
    """``hbe export-result``: a saved run's quantities as CSV or OpenSim storage files."""
    from .io.storage import QUANTITIES
    from .sim import Result
    from .sim.result import ResultFormatError

    src = Path(args.result)
    folder = _run_folder(src)
    path = folder / "result.npz" if folder else src
    try:
        res = Result.load(path)
    except (ResultFormatError, FileNotFoundError) as e:
        print(f"hbe export-result: {e}", file=sys.stderr)
        return 2
    what = list(QUANTITIES) if not args.what or "all" in args.what else list(dict.fromkeys(args.what))
    out = Path(args.out) if args.out else (src if src.is_dir() else src.parent)
    out.mkdir(parents=True, exist_ok=True)
    targets = {w: out / f"{w}.{args.format}" for w in what}
    taken = [str(p) for p in targets.values() if p.exists()]
    if taken and not args.overwrite:
        print(f"hbe export-result: {', '.join(taken)} exist(s); pass --overwrite or choose another --out",
              file=sys.stderr)
        return 2
    model = None
    if "generalized_forces" in what:
        import hbe_sym

        model = hbe_sym.load_model(args.subject)
        if tuple(model.coordinate_names) != tuple(res.coordinate_names):
            print(f"hbe export-result: the model of {args.subject or 'the default subject'} does not have the run's "
                  f"coordinates ({model.nq} against {len(res.coordinate_names)}); give the run's --subject, or leave "
                  "generalized_forces out of --what", file=sys.stderr)
            return 2
    for w, p in targets.items():
        try:
            if args.format == "csv":
                res.to_csv(p, w, model=model, overwrite=args.overwrite)
            elif args.format == "sto":
                res.to_sto(p, w, model=model, overwrite=args.overwrite)
            else:
                res.to_mot(p, w, model=model, overwrite=args.overwrite)
        except ValueError as e:
            print(f"hbe export-result: {w}: {e}", file=sys.stderr)
            return 2
        print(f"wrote {p}")
    return 0


def cmd_mocap(args) -> int:
    """``hbe mocap``: a lab trial's joint angles, moments, powers and reactions (issue 13 §2)."""
    import hbe_sym
    from .body.lower_body import lower_body
    from .body.subject import Subject
    from .io import mocap

    def read(path, what):
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"{what} {p}: no such file")
        kw = {} if args.rotation is None else {"rotation": args.rotation}
        if p.suffix.lower() == ".c3d":
            return mocap.read_c3d(p, **kw)
        if p.suffix.lower() == ".trc":
            return mocap.read_trc(p, **kw)
        raise ValueError(f"{what} {p}: expected a .c3d or .trc file")

    out = Path(args.out)
    names = {"angles": "angles.mot", "moments": "inverse_dynamics.sto", "powers": "powers.sto",
             "reactions": "joint_reactions.sto", "table": "lab.csv"}
    taken = [str(out / f) for f in names.values() if (out / f).exists()]
    if taken and not args.overwrite:
        print(f"hbe mocap: {', '.join(taken)} exist(s); pass --overwrite or choose another --out", file=sys.stderr)
        return 2
    try:
        trial, static = read(args.trial, "trial"), read(args.static, "static trial")
        reactions = mocap.read_grf_mot(args.grf) if args.grf else None
        mm = mocap.read_marker_map(args.markers) if args.markers else \
            mocap.MarkerMap(mocap.PIG_LOWER_LANDMARKS, mocap.PIG_LOWER_BODIES)
        kw = {k: getattr(args, k) for k in ("height", "mass", "sex") if getattr(args, k) is not None}
        subject = Subject(**kw)
        cutoff = args.cutoff if args.cutoff == "residual" else float(args.cutoff)
        cm = hbe_sym.build(lower_body(subject))
        sc, res = mocap.process_trial(cm, subject, static, trial, mm, reactions=reactions, cutoff_hz=cutoff,
                                      model_of=lower_body)
    except ValueError as e:
        print(f"hbe mocap: {e}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    ow = args.overwrite
    res.to_sto(out / names["angles"], "coordinates", overwrite=ow)
    res.to_sto(out / names["moments"], "generalized_forces", overwrite=ow)
    res.to_sto(out / names["powers"], "powers", overwrite=ow)
    res.to_sto(out / names["reactions"], "joint_wrenches", overwrite=ow)
    res.dataframe().to_csv(out / names["table"])
    print(f"scaled to {args.static}: {len(sc.markers)} landmarks, RMS {1000 * sc.rms:.1f} mm; "
          + ", ".join(f"{k.split('.', 1)[1]} {v:.3f} m" for k, v in sc.parameters.items()))
    print(f"IK: {len(res.ik.markers)} markers, RMS {1000 * np.mean(res.ik.rms):.1f} mm (worst frame "
          f"{1000 * res.ik.rms.max():.1f} mm); filtered at {res.cutoff_hz:.2f} Hz")
    for c in res.contacts:
        print(f"  {c.plate} on {c.body} {c.t_start:.3f}..{c.t_end:.3f} s (centre of pressure {1000 * c.distance:.0f} mm "
              f"from its nearest point)")
    root = np.abs(res.tau[:, :6]).max(axis=0)
    print(f"root residual loads (max): forces {np.round(root[:3], 1).tolist()} N, moments "
          f"{np.round(root[3:], 1).tolist()} N m")
    for f in names.values():
        print(f"wrote {out / f}")
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="hbe", description="HBE-Sym: human biodynamics model compiler")
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="generate and compile a model (or load it from the cache)")
    _subject_args(b)
    b.add_argument("--force", action="store_true", help="rebuild even if cached")
    b.add_argument("--check", action="store_true", help="compare with the numpy reference")
    b.set_defaults(func=cmd_build)
    e = sub.add_parser("export", help="write URDF / MJCF")
    _subject_args(e)
    e.add_argument("--urdf")
    e.add_argument("--mjcf")
    e.add_argument("--overwrite", action="store_true")
    e.set_defaults(func=cmd_export)
    i = sub.add_parser("info", help="list bodies, joints and free coordinates")
    _subject_args(i)
    i.add_argument("--strength", action="store_true",
                   help="list the subject's joint strengths per coordinate and direction, with their sources")
    i.set_defaults(func=cmd_info)
    n = sub.add_parser("inspect", help="print the symbolic equations of a small model, a chain of a large one, "
                                         "or one joint")
    _inspect_args(n)
    n.set_defaults(func=cmd_inspect)
    from .scenarios import SCENARIOS

    r = sub.add_parser("run", help="run a scenario and write its result, report and figures into --out")
    r.add_argument("--list", action="store_true", help="name the scenarios and their options")
    rs = r.add_subparsers(dest="scenario")
    for name, (fn, _) in SCENARIOS.items():
        _add_scenario_parser(rs, name, fn)
    r.set_defaults(func=lambda a: (print(_list_scenarios()) or 0) if a.list or a.scenario is None else 0)
    pop = sub.add_parser("population", help="run a scenario for every subject of a table (serially or on Dask) "
                                            "and write one row per subject")
    ps = pop.add_subparsers(dest="scenario", required=True)
    for name, (fn, _) in SCENARIOS.items():
        _add_population_parser(ps, name, fn)
    rep = sub.add_parser("report", help="re-render report.html and the figures of a scenario output folder")
    rep.add_argument("folder")
    rep.set_defaults(func=cmd_report)
    v = sub.add_parser("view", help="write the 3D viewer page (one self-contained HTML file) of a saved run")
    v.add_argument("result", help="a result.npz, a streamed result folder, or a folder written by hbe run")
    v.add_argument("--out", help="the page (default: view.html beside the result)")
    v.add_argument("--subject", dest="source", help="the subject or tree .toml file the run used "
                   "(default: the one the folder's report names, else the default subject)")
    v.add_argument("--height", type=float, help="subject height, m")
    v.add_argument("--mass", type=float, help="subject mass, kg")
    v.add_argument("--sex", choices=("male", "female"))
    v.add_argument("--every", type=int, default=1, help="draw every N-th record (default 1)")
    v.add_argument("--force-scale", type=float, default=None, help="N per metre of force arrow "
                   "(default: the subject's weight)")
    v.add_argument("--overwrite", action="store_true", help="replace an existing page")
    v.set_defaults(func=cmd_view)
    from .io.storage import QUANTITIES

    x = sub.add_parser("export-result", help="write a saved run's coordinates, speeds, generalized forces, joint "
                                              "wrenches and contact forces as CSV or OpenSim .sto / .mot files",
                       description="Write a saved run (a folder written by hbe run, a result.npz, or a streamed "
                                   "run's folder) as files other tools read: one file per quantity, <what>.<format>. "
                                   ".mot: rotations in degrees (inDegrees=yes, as OpenSim's motions); .sto: radians "
                                   "(inDegrees=no, as OpenSim 4's states); csv: SI, radians.")
    x.add_argument("result", help="a folder written by hbe run, a result.npz, or a streamed run's folder")
    x.add_argument("--format", required=True, choices=("csv", "sto", "mot"))
    x.add_argument("--what", nargs="+", choices=QUANTITIES + ("all",), default=None,
                   help="the quantities (default: all)")
    x.add_argument("--out", help="the folder for the files (default: the result's folder)")
    x.add_argument("--subject", help="the run's subject .toml, for the generalized forces (default: the default subject)")
    x.add_argument("--overwrite", action="store_true", help="replace files of an earlier export")
    x.set_defaults(func=cmd_export_result)
    mc = sub.add_parser("mocap", help="a lab trial's joint angles, moments, powers and reactions from its markers "
                                      "and force plates (C3D or TRC + OpenSim GRF .mot)",
                        description="Scale the subject's lower body to a static trial, register the trial's markers "
                                    "on it, fit them by inverse kinematics, filter (zero-lag Butterworth), "
                                    "differentiate and run the inverse dynamics with the force plates on the feet "
                                    "they are under. Writes angles.mot, inverse_dynamics.sto, powers.sto, "
                                    "joint_reactions.sto and lab.csv into --out.")
    mc.add_argument("trial", help="the trial's markers (.c3d with its force plates, or .trc with --grf)")
    mc.add_argument("--static", required=True, help="the static trial (.c3d or .trc)")
    mc.add_argument("--grf", help="an OpenSim ground-reaction .mot (default: the C3D's force plates)")
    mc.add_argument("--markers", help="a marker map .toml ([landmarks], [bodies], [weights]; default: Plug-in Gait's "
                                      "lower-body markers)")
    mc.add_argument("--height", type=float, help="subject height, m")
    mc.add_argument("--mass", type=float, help="subject mass, kg")
    mc.add_argument("--sex", choices=("male", "female"))
    mc.add_argument("--cutoff", default="6", help="the filter's cut-off, Hz, or 'residual' (Winter's residual "
                                                 "analysis); default 6")
    mc.add_argument("--rotation", choices=("y_up", "z_up"), default=None,
                    help="the lab's axes (default: y_up for TRC, z_up for C3D)")
    mc.add_argument("--out", required=True, help="the folder for the files")
    mc.add_argument("--overwrite", action="store_true", help="replace files of an earlier run")
    mc.set_defaults(func=cmd_mocap)
    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
