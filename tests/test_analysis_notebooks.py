"""The analysis notebooks run top to bottom, headless, on the hand-made sweep and on an empty
root; their .py (jupytext percent) and .ipynb twins hold the same code."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

import jupytext  # noqa: F401  (the test extra installs these; missing ones must fail, not skip)
import nbclient
import nbformat

try:
    from analysis_fixtures import make_fixture_sweep
except ImportError:
    from tests.analysis_fixtures import make_fixture_sweep

NB_DIR = Path(__file__).resolve().parents[1] / "analysis"
NOTEBOOKS = ["static_worlds", "dynamic_world"]


def run_notebook(name: str, sweep_root: Path) -> list[str]:
    """Execute analysis/<name>.ipynb with QDRL_SWEEP_ROOT=sweep_root; return its text outputs."""
    nb = nbformat.read(NB_DIR / f"{name}.ipynb", as_version=4)
    old = os.environ.get("QDRL_SWEEP_ROOT")
    old_backend = os.environ.get("MPLBACKEND")
    os.environ["QDRL_SWEEP_ROOT"] = str(sweep_root)
    os.environ["MPLBACKEND"] = "Agg"  # headless; the notebooks display figures explicitly
    try:
        nbclient.NotebookClient(nb, timeout=180, kernel_name="python3",
                                resources={"metadata": {"path": str(NB_DIR)}}).execute()
    finally:
        for key, val in (("QDRL_SWEEP_ROOT", old), ("MPLBACKEND", old_backend)):
            if val is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = val
    texts = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            if o.get("output_type") == "stream":
                texts.append(o["text"])
            elif "data" in o:
                texts.append(o["data"].get("text/markdown", "") + o["data"].get("text/plain", ""))
                if "image/png" in o["data"]:
                    texts.append("<image/png>")
    return texts


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    return make_fixture_sweep(tmp_path_factory.mktemp("sweep"))


def test_static_notebook_on_fixture(sweep):
    out = "\n".join(run_notebook("static_worlds", sweep))
    assert "23 runs loaded" in out
    assert "**Table res3.**" in out and "**1,250**" in out and "**Table scaling_vs_paper.**" in out
    assert "no complete 5x5 runs" in out
    assert out.count("<image/png>") == 3  # Figures box, best_20 and profiles
    assert "**Table aggregates.**" in out and "**Table improvement.**" in out
    assert "**Table kaplan_meier.**" in out and "**Table logrank.**" in out
    assert ("warning: runs compared with the paper at another budget: 3x3 and 4x4 trained for 4,000 iterations, "
            "the paper's 50,000; dynamic trained for 1,000 iterations, the paper's 100,000") in out


def test_dynamic_notebook_on_fixture(sweep):
    out = "\n".join(run_notebook("dynamic_world", sweep))
    assert "5 dynamic-world runs, 25 evaluations" in out
    assert "**Table dyn_stats.**" in out and "81,500" in out
    assert out.count("<image/png>") == 1  # Figure dyn_res


def test_notebooks_on_empty_root(tmp_path):
    assert "no dynamic-world runs" in "\n".join(run_notebook("dynamic_world", tmp_path))
    assert "no complete 3x3 runs" in "\n".join(run_notebook("static_worlds", tmp_path))


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_py_and_ipynb_are_paired(name):
    py = jupytext.read(NB_DIR / f"{name}.py")
    nb = nbformat.read(NB_DIR / f"{name}.ipynb", as_version=4)
    src = lambda n: [(c.cell_type, c.source.strip()) for c in n.cells]  # noqa: E731
    assert src(py) == src(nb), f"analysis/{name}.py and .ipynb differ: run `jupytext --sync analysis/{name}.py`"


def test_the_notebooks_read_several_roots_as_one_sweep(tmp_path):
    static = make_fixture_sweep(tmp_path / "static", dynamic=False)
    dynamic = make_fixture_sweep(tmp_path / "dynamic", static=False)
    roots = os.pathsep.join([str(static), str(dynamic)])
    out = "\n".join(run_notebook("static_worlds", roots))
    assert f"sweep root: {static.resolve()}, {dynamic.resolve()}" in out
    assert "23 runs loaded" in out and "**Table res3.**" in out
    out = "\n".join(run_notebook("dynamic_world", roots))
    assert "5 dynamic-world runs, 25 evaluations" in out
    missing = tmp_path / "nope"
    out = "\n".join(run_notebook("dynamic_world", os.pathsep.join([str(dynamic), str(missing)])))
    assert f"{missing}: not a directory: set QDRL_SWEEP_ROOT to sweep roots" in out
