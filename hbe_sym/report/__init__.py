"""A scenario's output folder: the result, the report, the figures.

:func:`write` puts into a folder

=================== ===========================================================================
``result.npz``      the run (:meth:`hbe_sym.sim.Result.save`, format ``hbe-sym-result`` v1)
``report.json``     ``{"format": "hbe-sym-report", "version": 1, "scenario", "options",
                    "subject", "report", "build", "run", "hbe_sym"}``; the report's figures in SI
``report.html``     the same, readable: figures judged against their limits, the checks of the
                    run, the plots embedded (self-contained, no network access)
``pulse.csv``       the frame's acceleration pulse: ``t_s,acceleration_m_s2`` (when there is one)
``figures/*.png``   each plot as a file
``view.html``       the run in 3D, animated (:func:`hbe_sym.viewer.write_view`; self-contained)
=================== ===========================================================================

:func:`render` re-renders ``report.html`` and the figures from a folder's saved files
(``hbe report DIR``). Nothing in a folder is overwritten unless asked: every file is written
beside its place and moved in, so a failed write leaves the folder as it was.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .._version import __version__
# numpy scalars and arrays to JSON numbers and lists, as the result's own metadata
from ..sim.result import _json_default, read_json_document
from .figures import scenario_figures
from .html import png_bytes, render_html
from .limits import LIMITS, Limit, judge

__all__ = ["write", "render", "load_report", "check_free", "ReportError", "LIMITS", "Limit", "judge", "REPORT_FORMAT", "FILES"]

REPORT_FORMAT = "hbe-sym-report"
REPORT_VERSION = 1
#: the files :func:`write` owns in a folder
FILES = ("result.npz", "report.json", "report.html", "pulse.csv", "figures", "view.html")


class ReportError(ValueError):
    """A folder that is not a readable scenario output."""


def _document(sr, build: dict | None) -> dict:
    res = sr.result
    run = {k: res.info[k] for k in ("integrator", "dt", "steps", "rejected", "wall_time", "status", "seed")
           if k in res.info}
    run["records"] = len(res)
    run["t_end"] = float(res.t[-1]) if len(res) else 0.0
    return {"format": REPORT_FORMAT, "version": REPORT_VERSION, "scenario": sr.name, "options": sr.options,
            "subject": getattr(sr, "subject", None) or {}, "report": sr.report, "build": build or {}, "run": run,
            "hbe_sym": __version__}


def _figures(doc: dict, res, pulse) -> dict:
    bw = doc.get("subject", {}).get("weight_N")
    figs = scenario_figures(doc["scenario"], res, doc["report"], *(pulse if pulse is not None else (None, None)),
                            body_weight=bw)
    return {k: png_bytes(f) for k, f in figs.items()}


def check_free(out, overwrite: bool = False) -> None:
    """Raise ``FileExistsError`` if ``out`` is a file, or a folder holding any of :data:`FILES`
    (unless ``overwrite``)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} is a file, not a folder")
    if out.is_dir() and not overwrite:
        taken = sorted(p.name for p in out.iterdir() if p.name in FILES)
        if taken:
            raise FileExistsError(f"{out} already holds {', '.join(taken)}; pass overwrite=True (hbe run --overwrite) "
                                  f"or choose another folder")


def _install(out: Path, staged: Path) -> None:
    # move each staged file into place (a folder of figures is replaced whole)
    for p in staged.iterdir():
        dest = out / p.name
        if p.is_dir():
            if dest.exists():
                shutil.rmtree(dest)
            os.replace(p, dest)
        else:
            os.replace(p, dest)


def _stage_rendered(stage: Path, doc: dict, pngs: dict) -> None:
    (stage / "report.json").write_text(json.dumps(doc, indent=1, default=_json_default))
    figdir = stage / "figures"
    figdir.mkdir()
    for name, png in pngs.items():
        (figdir / f"{name}.png").write_bytes(png)
    (stage / "report.html").write_text(render_html(doc, pngs), encoding="utf-8")


def _view_model(sr, model):
    """The model of the run's viewer page: the one given, else the subject the report names."""
    if model is not None:
        return model
    subj = getattr(sr, "subject", None) or {}
    if {"height", "mass_kg", "sex"} <= set(subj):
        from ..body.subject import Subject

        return Subject(height=subj["height"], mass=subj["mass_kg"], sex=subj["sex"])
    return None


def write(sr, out, overwrite: bool = False, build: dict | None = None, model=None) -> Path:
    """Write a :class:`hbe_sym.scenarios.ScenarioResult` into the folder ``out`` (created if
    missing); returns the path of ``report.html``. ``build``: the model's build information
    (``CompiledModel.build_info``) for the page. ``model``: the CompiledModel (or Model,
    Subject) the run used, for ``view.html`` (default: the subject the report names). Raises
    ``FileExistsError`` if ``out`` holds any of :data:`FILES` and ``overwrite`` is false."""
    out = Path(out)
    check_free(out, overwrite)
    out.mkdir(parents=True, exist_ok=True)
    doc = _document(sr, build)
    pulse = getattr(sr, "pulse", None)
    pngs = _figures(doc, sr.result, pulse)
    stage = Path(tempfile.mkdtemp(prefix=".hbe-report-", dir=out))
    try:
        sr.result.save(stage / "result.npz")
        if pulse is not None:
            np.savetxt(stage / "pulse.csv", np.c_[pulse[0], pulse[1]], delimiter=",",
                       header="t_s,acceleration_m_s2", comments="")
        _stage_rendered(stage, doc, pngs)
        from ..viewer import write_view

        write_view(sr.result, _view_model(sr, model), stage / "view.html", environment=sr.environment,
                   title=f"{doc['scenario']}: HBE-Sym")
        _install(out, stage)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out / "report.html"


def load_report(folder) -> dict:
    """The ``report.json`` document of a scenario output folder."""
    folder = Path(folder)
    path = folder / "report.json"
    if not path.is_file():
        raise ReportError(f"{folder}: no report.json (not a scenario output folder written by hbe run)")
    return read_json_document(path, REPORT_FORMAT, REPORT_VERSION, ReportError)


def render(folder) -> Path:
    """Re-render ``report.html`` and ``figures/`` of a scenario output folder from its
    ``result.npz``, ``report.json`` and ``pulse.csv``; returns the page's path."""
    from ..sim import Result

    folder = Path(folder)
    doc = load_report(folder)
    if not (folder / "result.npz").is_file():
        raise ReportError(f"{folder}: no result.npz")
    res = Result.load(folder / "result.npz")
    pulse = None
    if (folder / "pulse.csv").is_file():
        tab = np.loadtxt(folder / "pulse.csv", delimiter=",", skiprows=1, ndmin=2)
        pulse = (tab[:, 0], tab[:, 1])
    pngs = _figures(doc, res, pulse)
    stage = Path(tempfile.mkdtemp(prefix=".hbe-report-", dir=folder))
    try:
        _stage_rendered(stage, doc, pngs)
        (stage / "report.json").unlink()
        _install(folder, stage)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return folder / "report.html"
