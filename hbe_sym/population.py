"""Population studies: one scenario over an ensemble of subjects, serially or on Dask.

>>> from hbe_sym import population                                        # doctest: +SKIP
>>> table = population.sweep(height=[1.60, 1.75, 1.90], mass=[60.0, 80.0])   # 6 subjects
>>> df = population.run("ejection", table, peak_g=12.0)                   # a LocalCluster
>>> population.summarize(df)[["mean", "sd", "p5", "p95", "ci_low", "ci_high"]]

:func:`run` gives one row per subject: the subject's inputs (``height``, ``mass``, ``sex``
and one column per overridden Subject parameter), the ``seed`` derived from them, the run's
``status`` (``"ok"`` or ``"failed"``) and ``error`` text, the report's figures flattened into
columns (``spine_compression_peak.L5_S1``, ``spine_jolt_peak.L5_S1.rotational``,
``check.energy_balance``, ...), and where and how long it ran (``worker``, ``wall_s``).
:func:`summarize` gives the mean, the standard deviation, the 5/50/95 % percentiles and a
bootstrap confidence interval of the mean of every numeric figure over the runs that are ok.

Execution. Every subject of the default skeleton has one topology, so one compiled library
runs them all (:meth:`~hbe_sym.api.CompiledModel.with_subject`): the driver builds (or loads)
it once before anything is sent, and each worker loads it once, on its first subject, into a
module-level cache keyed by the build's cache key (:func:`hbe_sym.codegen.build.build_key`).
``client=None`` starts a ``dask.distributed.LocalCluster`` (one single-threaded worker process
per core, or ``workers=N``) when Dask is installed and runs serially otherwise;
``client="serial"`` forces the serial path; a ``dask.distributed.Client`` runs on that cluster
(its workers need this package and the same cache folder, or they build the library once each
into their own). A task on a worker that dies is rerun elsewhere by the scheduler (up to
``distributed.scheduler.allowed-failures`` times; after that the subject's row is marked failed
with the reason); the frame is assembled by subject number, so no subject is lost or doubled.

Reproducibility. A subject's run depends only on its inputs and the scenario's options: the
scenarios are deterministic, the compiled code is re-entrant, and every subject gets its own
seed (:func:`subject_seed`, a hash of its inputs and of the study's ``seed`` option if given,
never a process-wide counter or the clock), passed to a scenario that takes ``seed`` and set as the NumPy and ``random`` global seeds during
its run (restored after), and every run uses one BLAS/LAPACK thread (threadpoolctl), whatever the
machine's cores: the seated settles' least-squares solves (LAPACK) give other last bits with other
thread counts. The same subject gives the same figures bit for bit on any worker.
"""

from __future__ import annotations

import contextlib
import difflib
import hashlib
import inspect
import itertools
import json
import math
import os
import random
import socket
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np
from threadpoolctl import threadpool_limits

__all__ = ["run", "summarize", "sweep", "fuzzy", "subject_table", "subject_seed", "flatten_report",
           "INPUT_COLUMNS", "STATUS_COLUMNS"]

#: the subject columns every table has (then any Subject parameter names, as overrides)
INPUT_COLUMNS = ("height", "mass", "sex")
#: a table may label its subjects in this optional column (kept in the results)
LABEL_COLUMN = "label"
#: the run's own columns in the results
STATUS_COLUMNS = ("seed", "status", "error")
#: where and how long each subject ran (differ between runs; not part of the reports)
PROVENANCE_COLUMNS = ("worker", "wall_s")
#: names of the components of a report's tuple figures (else the index is used)
TUPLE_PARTS = {"spine_jolt_peak": ("rotational", "translational")}
#: report figures that list only their non-zero entries: a missing entry is 0
SPARSE_FIGURES = ("rom_overshoot_deg",)
#: a report's vectors up to this length are figures (one column each); longer ones are series, left out
MAX_VECTOR = 6
#: scenario options the study controls itself
_RESERVED = ("model", "progress")


def _pandas():
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("hbe_sym.population needs pandas: pip install 'hbe-sym[population]'") from None
    return pd


# -- subjects ----------------------------------------------------------------------------------

def _spec_of_subject(s) -> dict:
    return {"height": float(s.height), "mass": float(s.mass), "sex": str(s.sex),
            "overrides": {str(k): float(v) for k, v in s.overrides.items()}}


def _subject(spec: dict):
    from .body.subject import Subject

    return Subject(spec["height"], spec["mass"], spec["sex"], spec["overrides"])


def subject_seed(spec: Mapping, study: int | None = None) -> int:
    """The seed of a subject's run: the first 63 bits of the SHA-256 of its inputs (height, mass,
    sex, overrides; as canonical JSON) and of the study's own ``seed`` option when it gives one,
    so it depends on nothing but the subject (and that seed)."""
    doc = {"height": float(spec["height"]), "mass": float(spec["mass"]), "sex": str(spec["sex"]),
           "overrides": {str(k): float(v) for k, v in sorted(dict(spec.get("overrides", {})).items())}}
    if study is not None:
        doc["study"] = int(study)
    digest = hashlib.sha256(json.dumps(doc, sort_keys=True).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def _number(where: str, column: str, value) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{where}: {column} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {column} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{where}: {column} is empty or not finite ({value!r}); every subject needs one")
    return x


def subject_table(subjects, source: str = "subjects") -> list:
    """The checked subject specs of an ensemble: a list of dicts ``height, mass, sex, overrides,
    label``.

    Parameters
    ----------
    subjects : a list of :class:`~hbe_sym.body.subject.Subject` (e.g. ``FuzzySet.subjects``), a
        pandas DataFrame or the path of a CSV file with columns ``height`` (m), ``mass`` (kg),
        ``sex`` (``male``/``female``), an optional ``label``, and any Subject parameter names
        (overrides; an empty cell keeps the subject's own value), or a list of dicts of the same
        keys.
    source : how error messages name the ensemble.

    Raises
    ------
    ValueError
        an empty ensemble, a missing column, an unknown parameter column, or a value the Subject
        rejects (naming the row, the column and the value).
    """
    from .body.subject import Subject

    if isinstance(subjects, (str, os.PathLike)):
        path = Path(subjects)
        if not path.is_file():
            raise ValueError(f"subject table {path}: no such file")
        pd = _pandas()
        try:
            frame = pd.read_csv(path)
        except (ValueError, OSError) as e:
            raise ValueError(f"subject table {path}: cannot be read as CSV ({e})") from None
        return subject_table(frame, source=f"subject table {path}")
    if hasattr(subjects, "columns") and hasattr(subjects, "to_dict"):
        frame = subjects
        cols = list(frame.columns)
        if all(c in cols for c in STATUS_COLUMNS):
            # the results of a study: its subjects are the columns before its seed
            frame = frame[cols[:cols.index("seed")]]
        missing = [c for c in INPUT_COLUMNS if c not in frame.columns]
        if missing:
            raise ValueError(f"{source}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}; "
                             f"a subject table has the columns {', '.join(INPUT_COLUMNS)}, an optional "
                             f"{LABEL_COLUMN}, and Subject parameter names as overrides "
                             f"(got {', '.join(map(str, frame.columns))})")
        rows = frame.to_dict("records")
        known = Subject().parameters
        params = [c for c in frame.columns if c not in INPUT_COLUMNS and c != LABEL_COLUMN]
        for c in params:
            if str(c) not in known:
                close = difflib.get_close_matches(str(c), list(known), n=3, cutoff=0.6)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise ValueError(f"{source}: column {c!r} is neither {', '.join(INPUT_COLUMNS)}, {LABEL_COLUMN} "
                                 f"nor a Subject parameter name{hint}")
        specs = []
        for i, r in enumerate(rows):
            where = f"{source} row {i}"
            ov = {}
            for c in params:
                v = r[c]
                if v is None or (isinstance(v, float) and math.isnan(v)):
                    continue
                ov[str(c)] = _number(where, str(c), v)
            d = {k: r[k] for k in INPUT_COLUMNS}
            if LABEL_COLUMN in r:
                d[LABEL_COLUMN] = r[LABEL_COLUMN]
            d["overrides"] = ov
            specs.append(d)
        return subject_table(specs, source=source)
    try:
        members = list(subjects)
    except TypeError:
        raise ValueError(f"{source}: an ensemble is a list of Subjects, a DataFrame or CSV path of subjects, "
                         f"or population.sweep(...); got {type(subjects).__name__}") from None
    if not members:
        raise ValueError(f"{source}: the ensemble is empty; give at least one subject")
    specs = []
    for i, m in enumerate(members):
        where = f"{source} row {i}" if not isinstance(m, Subject) else f"{source} item {i}"
        if isinstance(m, Subject):
            spec = _spec_of_subject(m)
            spec["label"] = None
            specs.append(spec)
            continue
        if not isinstance(m, Mapping):
            raise ValueError(f"{where}: {type(m).__name__} {m!r:.60} is not a Subject or a mapping of "
                             f"{', '.join(INPUT_COLUMNS)}")
        missing = [c for c in INPUT_COLUMNS if c not in m]
        if missing:
            raise ValueError(f"{where}: missing {', '.join(missing)}")
        sex = m["sex"]
        if sex not in ("male", "female"):
            raise ValueError(f"{where}: sex must be 'male' or 'female', got {sex!r}")
        spec = {"height": _number(where, "height", m["height"]), "mass": _number(where, "mass", m["mass"]),
                "sex": sex, "overrides": {str(k): _number(where, str(k), v)
                                          for k, v in dict(m.get("overrides") or {}).items()},
                "label": m.get(LABEL_COLUMN)}
        # the Subject checks the ranges and every override (names and values)
        try:
            _subject(spec)
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        specs.append(spec)
    return specs


def sweep(height: Iterable[float] | float = 1.75, mass: Iterable[float] | float = 77.7,
          sex: Iterable[str] | str = "male", **parameters) -> Any:
    """A full-factorial parameter sweep as a subject table (a DataFrame for :func:`run`).

    Each argument is one value or a list of values; the table has one row per combination, in
    the order of ``itertools.product(height, mass, sex, *parameters)``. ``parameters`` are
    Subject parameter names (pass dotted names as ``**{"segment.head.mass": [4.0, 5.0]}``).

    >>> sweep(height=[1.6, 1.8], mass=[60.0, 80.0]).shape                  # doctest: +SKIP
    (4, 3)
    """
    pd = _pandas()

    def levels(name, v):
        vals = [v] if isinstance(v, (str, int, float)) else list(v)
        if not vals:
            raise ValueError(f"sweep: {name} has no values")
        return vals

    axes = {"height": levels("height", height), "mass": levels("mass", mass), "sex": levels("sex", sex)}
    axes.update({k: levels(k, v) for k, v in parameters.items()})
    rows = [dict(zip(axes, combo)) for combo in itertools.product(*axes.values())]
    return pd.DataFrame(rows, columns=list(axes))


def fuzzy(fuzzy_set, subject, n: int, seed: int = 0) -> Any:
    """``n`` samples of a :class:`~hbe_sym.body.fuzzy.FuzzySet` around ``subject`` as a subject
    table: the subject's height, mass, sex and overrides, and one column per fuzzy parameter
    (:meth:`FuzzySet.sample` with ``seed``: the same seed gives the same table bit for bit)."""
    pd = _pandas()
    if seed is None:
        raise ValueError("fuzzy: seed must be an integer (a population study is reproducible)")
    fuzzy_set._check_names(subject)
    base = {"height": subject.height, "mass": subject.mass, "sex": subject.sex}
    rows = [{**base, **subject.overrides, **d} for d in fuzzy_set.sample(n, seed)]
    return pd.DataFrame(rows, columns=list(base) + list(dict.fromkeys([*subject.overrides, *fuzzy_set])))


# -- reports -----------------------------------------------------------------------------------

def flatten_report(report: Mapping) -> dict:
    """The report's figures as ``{column: scalar}``.

    Nested dicts join their keys with dots (``spine_compression_peak.L5_S1``), tuples name their
    parts by :data:`TUPLE_PARTS` (``spine_jolt_peak.L5_S1.rotational``) or index (so do vectors of
    up to :data:`MAX_VECTOR` values; longer arrays are series, not figures, and are left out), None
    stays missing, each check gives
    ``check.<name>`` (its value) and ``check.<name>.passed``; ``not_computed`` becomes one text
    column (``label: reason; ...``, empty when every figure was computed).
    """
    out: dict = {}

    def put(prefix, v, parts=None):
        if isinstance(v, np.ndarray):
            if v.ndim == 0:
                v = v.item()
            elif v.ndim == 1 and v.size <= MAX_VECTOR:
                v = v.tolist()
            else:
                return  # a series over the run is not a figure
        if v is None:
            out[prefix] = None  # a figure the run did not reach (missing in the frame)
        elif isinstance(v, Mapping):
            for k, x in v.items():
                put(f"{prefix}.{k}", x, parts)
        elif isinstance(v, (tuple, list)):
            for i, x in enumerate(v):
                name = parts[i] if parts is not None and i < len(parts) else str(i)
                put(f"{prefix}.{name}", x)
        elif isinstance(v, (bool, np.bool_)):
            out[prefix] = bool(v)
        elif isinstance(v, (int, float, np.integer, np.floating)):
            out[prefix] = float(v)
        else:
            out[prefix] = str(v)

    for key, value in report.items():
        if key == "not_computed":
            out["not_computed"] = "; ".join(f"{k}: {why}" for k, why in dict(value).items())
        elif key == "checks":
            for name, c in dict(value).items():
                out[f"check.{name}"] = float(c["value"])
                out[f"check.{name}.passed"] = bool(c["passed"])
        else:
            put(key, value, TUPLE_PARTS.get(key))
    return out


# -- scenarios ---------------------------------------------------------------------------------

def _scenario(scenario) -> tuple:
    """(name, function) of a scenario name from :data:`hbe_sym.scenarios.SCENARIOS` (``-`` and
    ``_`` alike) or of a function ``f(model, **options) -> ScenarioResult``."""
    from .scenarios import SCENARIOS

    if callable(scenario):
        return getattr(scenario, "__name__", "scenario"), scenario
    if not isinstance(scenario, str):
        raise ValueError(f"scenario must be a name ({', '.join(SCENARIOS)}) or a function, got {scenario!r}")
    name = scenario.replace("_", "-")
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; the scenarios are {', '.join(SCENARIOS)}")
    return name, SCENARIOS[name][0]


def _check_options(name: str, fn: Callable, options: dict) -> None:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):  # pragma: no cover - builtins
        return
    params = sig.parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return
    allowed = [k for k in list(params)[1:] if k not in _RESERVED]
    for k in options:
        if k in _RESERVED:
            raise ValueError(f"scenario {name}: option {k!r} is set by population.run itself")
        if k not in allowed:
            close = difflib.get_close_matches(k, allowed, n=2, cutoff=0.5)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ValueError(f"scenario {name}: unknown option {k!r}{hint}; its options are {', '.join(allowed)}")


@contextlib.contextmanager
def _seeded(seed: int):
    # the global generators seeded for one run, the caller's state restored after
    np_state, py_state = np.random.get_state(), random.getstate()
    np.random.seed(seed % 2**32)
    random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(np_state)
        random.setstate(py_state)


#: compiled models loaded in this process, by (cache folder, build key): a worker loads a build once
_MODELS: dict = {}
#: how many builds this process has loaded (read by the tests through ``client.run``)
_LOADS = 0


def _base_model(model, cache: str | None):
    from .codegen.build import DEFAULT_FLAGS, build_key

    global _LOADS
    # a worker of a remote cluster without the driver's cache folder uses its own default one
    if cache is not None and not Path(cache).is_dir():
        cache = None
    key = (cache, build_key(model, DEFAULT_FLAGS)[0])
    cm = _MODELS.get(key)
    if cm is None:
        from .api import build

        cm = _MODELS[key] = build(model, cache=cache)
        _LOADS += 1
    return cm


def _run_one(task: dict) -> dict:
    """Run one subject (on a worker or in the driver): its row of the results."""
    from .sim import SimulationError
    from .sim.environment import EnvironmentError as SettleError

    spec, seed = task["spec"], task["seed"]
    fn = task["fn"]
    t0 = time.perf_counter()
    model = _subject(spec).model()
    cm = _base_model(model, task["cache"]).with_subject(model)
    kw = dict(task["options"])
    if task["takes_seed"]:
        kw["seed"] = seed
    row = {"status": "ok", "error": ""}
    try:
        # one BLAS/LAPACK thread, as on a Dask worker (its nanny sets OMP_NUM_THREADS=1): the
        # settles' least-squares solves give other last bits on other thread counts
        with _seeded(seed), threadpool_limits(limits=1):
            report = fn(cm, **kw).report
    except (SimulationError, SettleError) as e:
        # a subject whose run stops is a failed row with the reason (and the figures the run gave)
        row = {"status": "failed", "error": f"{type(e).__name__}: {e}"}
        report = getattr(e, "report", None) or {}
    row["figures"] = flatten_report(report)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["wall_s"] = time.perf_counter() - t0
    return row


# -- the study ---------------------------------------------------------------------------------

def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _dask():
    try:
        import distributed
    except ImportError:
        return None
    return distributed


def _progress(total: int, progress: bool, desc: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, disable=not progress, desc=desc, unit="subject", leave=False)


def run(scenario, subjects, client: Any = None, *, workers: int | None = None, cache=None,
        progress: bool = True, **options) -> Any:
    """Run ``scenario`` for every subject of ``subjects``: a DataFrame with one row per subject.

    Parameters
    ----------
    scenario : a name from :data:`hbe_sym.scenarios.SCENARIOS` (``"ejection"``,
        ``"frontal-crash"``; ``_`` for ``-`` is accepted), or a function of the same form
        ``f(model, **options) -> ScenarioResult`` (importable or picklable by the workers).
    subjects : an ensemble (see :func:`subject_table`): a list of Subjects (e.g.
        ``FuzzySet.subjects(...)``), a DataFrame or CSV path of subjects, :func:`sweep`,
        :func:`fuzzy`.
    client : None (a LocalCluster of ``workers`` processes when Dask is installed, else serial),
        ``"serial"`` (in this process), or a ``dask.distributed.Client``.
    workers : the LocalCluster's worker count (default: one per core).
    cache : the build folder (default: :func:`hbe_sym.codegen.build.cache_dir`); the workers
        load the build from there.
    progress : a tqdm bar over the subjects.
    **options : the scenario's options (``peak_g=12.0``, ``run_time=0.1``, ...). For a scenario
        that takes ``seed`` (``stand``'s noise), ``seed`` is the study's: each subject runs with
        :func:`subject_seed` of its inputs and that seed.

    Returns
    -------
    pandas.DataFrame
        indexed by subject number (``subject``, the ensemble's order): the inputs (``height``,
        ``mass``, ``sex``, ``label`` when given, one column per overridden parameter), ``seed``,
        ``status`` (``"ok"``/``"failed"``), ``error`` (the SimulationError's text, or empty), the
        flattened report (:func:`flatten_report`; a failed run keeps the figures of its finite
        records), ``worker`` and ``wall_s``.

    Raises
    ------
    ValueError
        an unknown scenario or option, an empty ensemble, a bad subject table.
    """
    pd = _pandas()
    name, fn = _scenario(scenario)
    _check_options(name, fn, options)
    specs = subject_table(subjects)
    serial = isinstance(client, str) and client == "serial"
    distributed = None if serial else _dask()
    if client is not None and not serial:
        if distributed is None or not isinstance(client, distributed.Client):
            raise ValueError(f"client must be None, 'serial' or a dask.distributed.Client, got {client!r}"
                             + ("" if distributed is not None else " (and dask.distributed is not installed)"))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if cache is not None:
        cache = str(Path(cache).resolve())
    try:
        takes_seed = "seed" in inspect.signature(fn).parameters
    except (TypeError, ValueError):  # pragma: no cover
        takes_seed = False
    # a seed given to a scenario that takes one is the study's: each subject's is derived from it
    options = dict(options)
    study = options.pop("seed", None) if takes_seed else None
    if study is not None and (isinstance(study, bool) or not isinstance(study, (int, np.integer)) or study < 0):
        raise ValueError(f"scenario {name}: seed must be a non-negative integer, got {study!r}")
    tasks = [{"index": i, "spec": {k: s[k] for k in ("height", "mass", "sex", "overrides")},
              "seed": subject_seed(s, study), "fn": fn, "options": options, "cache": cache, "takes_seed": takes_seed}
             for i, s in enumerate(specs)]

    # the build, made or loaded once here before anything runs, so no worker compiles
    from .codegen.build import cache_dir

    tasks_cache = cache if cache is not None else str(cache_dir().resolve())
    for t in tasks:
        t["cache"] = tasks_cache
    _base_model(_subject(tasks[0]["spec"]).model(), tasks_cache)

    rows = {}
    if distributed is None:
        with _progress(len(tasks), progress, name) as bar:
            for t in tasks:
                rows[t["index"]] = _run_one(t)
                bar.update(1)
    else:
        rows = _run_dask(distributed, client, tasks, workers, progress, name)

    # one row per subject, in the ensemble's order
    records = []
    for t, s in zip(tasks, specs):
        r = rows[t["index"]]
        rec = {"height": s["height"], "mass": s["mass"], "sex": s["sex"]}
        if any(x.get(LABEL_COLUMN) is not None for x in specs):
            rec[LABEL_COLUMN] = s.get(LABEL_COLUMN)
        rec.update(s["overrides"])
        rec.update(seed=t["seed"], status=r["status"], error=r["error"])
        clash = set(r["figures"]) & set(rec)
        if clash:  # pragma: no cover - report keys never look like subject parameters
            raise ValueError(f"report figures {sorted(clash)} clash with the subject's input columns")
        rec.update(r["figures"])
        rec.update(worker=r["worker"], wall_s=r["wall_s"])
        records.append(rec)
    df = pd.DataFrame.from_records(records, columns=_merged_order(records))
    # a sparse figure lists only its non-zero entries: absent is zero
    for col in df.columns:
        if any(col.startswith(f + ".") for f in SPARSE_FIGURES):
            df[col] = df[col].fillna(0.0)
    head = [c for c in df.columns if c not in PROVENANCE_COLUMNS]
    df = df[head + list(PROVENANCE_COLUMNS)]
    df.index.name = "subject"
    df.attrs["scenario"] = name
    # the options as plain values (a pulse table is named, not copied with every frame operation)
    df.attrs["options"] = {k: v if isinstance(v, (bool, int, float, str, type(None))) else type(v).__name__
                           for k, v in options.items()}
    df.attrs["seed"] = study
    return df


def _merged_order(records: list) -> list:
    """The union of the records' keys, each after the key it follows in the first record that has it
    (a figure only some subjects have keeps its place in the report's order)."""
    order: list = []
    seen: set = set()
    for rec in records:
        if seen.issuperset(rec):
            continue
        at = 0
        for k in rec:
            if k in seen:
                at = order.index(k) + 1
            else:
                order.insert(at, k)
                seen.add(k)
                at += 1
    return order


@contextlib.contextmanager
def _cancel_on_error(client, futures):
    # a study that stops (an error, Ctrl-C) takes its queued subjects off the cluster
    try:
        yield
    except BaseException:
        client.cancel(list(futures))
        raise


def _run_dask(distributed, client, tasks: list, workers: int | None, progress: bool, name: str) -> dict:
    import logging

    own = client is None
    cluster = None
    if own:
        # loopback only; no dashboard (the scheduler's HTTP routes on a free port)
        try:
            cluster = distributed.LocalCluster(n_workers=workers or _default_workers(), threads_per_worker=1,
                                               processes=True, host="127.0.0.1", dashboard_address=None,
                                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                               silence_logs=logging.ERROR)
        except RuntimeError as e:
            raise RuntimeError(f"population.run: the LocalCluster's workers did not start ({e}); the workers are "
                               "spawned processes that import the main module, so a script must call "
                               "population.run under `if __name__ == \"__main__\":`") from e
        client = distributed.Client(cluster)
    rows = {}
    study = uuid.uuid4().hex[:12]
    try:
        futures = {}
        for t in tasks:
            # each subject is its own task (two with the same inputs too), named after the study
            f = client.submit(_run_one, t, pure=False, key=f"hbe-{name}-{study}-{t['index']}")
            futures[f] = t["index"]
        with _progress(len(tasks), progress, name) as bar, _cancel_on_error(client, futures):
            for f in distributed.as_completed(list(futures)):
                i = futures[f]
                try:
                    rows[i] = f.result()
                except distributed.KilledWorker as e:
                    # the subject's task took down a worker every time it ran: a failed row
                    rows[i] = {"status": "failed", "error": f"KilledWorker: {e}", "figures": {},
                               "worker": "", "wall_s": float("nan")}
                bar.update(1)
    finally:
        if own:
            client.close()
            cluster.close()
    return rows


# -- summaries ---------------------------------------------------------------------------------

def _figure_columns(df) -> list:
    # the numeric columns after "error" are the report's; before it, the subject's
    cols = list(df.columns)
    start = cols.index("error") + 1 if "error" in cols else 0
    return [c for c in cols[start:] if c not in PROVENANCE_COLUMNS and df[c].dtype.kind in "fi"]


def summarize(df, columns: Iterable[str] | None = None, confidence: float = 0.95, n_resamples: int = 9999,
              seed: int = 0, failed: bool = False) -> Any:
    """Mean, standard deviation, percentiles and a bootstrap CI of the mean of each figure.

    Parameters
    ----------
    df : the frame of :func:`run`.  columns : the figures (default: every numeric report column).
    confidence : the CI's level.  n_resamples, seed : the bootstrap's (BCa,
        ``scipy.stats.bootstrap``; the seed makes it reproducible).
    failed : include the failed runs' partial figures (default: only ``status == "ok"``).

    Returns
    -------
    pandas.DataFrame
        one row per figure: ``n`` (finite values), ``mean``, ``sd`` (n - 1), ``p5``, ``p50``,
        ``p95`` (linear interpolation), ``ci_low``, ``ci_high``. A figure with fewer than two values
        has no sd or CI (NaN); one whose values are all equal has the CI ``(mean, mean)``.
    """
    pd = _pandas()
    from scipy import stats

    if not (0.0 < confidence < 1.0):
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    rows = df if failed or "status" not in df.columns else df[df["status"] == "ok"]
    cols = _figure_columns(df) if columns is None else list(columns)
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"summarize: no column {', '.join(map(repr, missing))} in the results")
    text = [c for c in cols if df[c].dtype.kind not in "fiub"]
    if text:
        raise ValueError(f"summarize: column {', '.join(map(repr, text))} is not numeric")
    kw = {"rng" if "rng" in inspect.signature(stats.bootstrap).parameters else "random_state":
          np.random.default_rng(seed)}
    out = []
    for c in cols:
        x = rows[c].to_numpy(dtype=float)
        x = x[np.isfinite(x)]
        n = len(x)
        r = {"figure": c, "n": n, "mean": float(np.mean(x)) if n else math.nan}
        r["sd"] = float(np.std(x, ddof=1)) if n > 1 else math.nan
        for p in (5, 50, 95):
            r[f"p{p}"] = float(np.percentile(x, p)) if n else math.nan
        if n < 2:
            lo = hi = math.nan
        elif np.all(x == x[0]):
            lo = hi = float(x[0])
        else:
            ci = stats.bootstrap((x,), np.mean, confidence_level=confidence, n_resamples=n_resamples,
                                 method="BCa", vectorized=True, **kw).confidence_interval
            lo, hi = float(ci.low), float(ci.high)
        r["ci_low"], r["ci_high"] = lo, hi
        out.append(r)
    res = pd.DataFrame(out, columns=["figure", "n", "mean", "sd", "p5", "p50", "p95", "ci_low", "ci_high"])
    return res.set_index("figure")
