"""The documentation stands alone: it cites the paper and docs/PAPER.md, never the development notes
(a spec file, work sessions or issues) that a reader of the repository does not have."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PLACES = ("README.md", "docs", "conf", "qdrl_torchrl", "sweeps")
SUFFIXES = {".md", ".py", ".yaml", ".yml", ".urdf", ".txt", ".sh", ""}
DEV_NOTES = re.compile(r"spec\.md|\bsessions?[ -]?\d|\bthe issues?\b|\(issues?\)|\bissue's\b", re.IGNORECASE)
SPEC = re.compile(r"\bSPEC\b")


def _files():
    for place in PLACES:
        path = REPO / place
        for f in [path] if path.is_file() else sorted(path.rglob("*")):
            if f.is_file() and f.suffix in SUFFIXES and "__pycache__" not in f.parts:
                yield f


def test_no_reference_to_development_notes():
    hits = [f"{f.relative_to(REPO)}:{n}: {line.strip()}"
            for f in _files() for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1)
            if DEV_NOTES.search(line) or SPEC.search(line)]
    assert not hits, "\n".join(hits)


def test_paper_page_exists_and_is_cited():
    paper = (REPO / "docs" / "PAPER.md").read_text()
    for label in ("Table `hyper`", "Table `res3`", "Table `dyn_stats`", "`conf_pqc`", "Sec. IV-A"):
        assert label in paper
    assert "docs/PAPER.md" in (REPO / "README.md").read_text()


def _python_block_after(text: str, marker: str) -> str:
    """The first fenced Python block after ``marker`` in a Markdown text."""
    rest = text[text.index(marker):]
    start = rest.index("```python\n") + len("```python\n")
    return rest[start:rest.index("```", start)]


def test_the_models_page_python_snippet_runs():
    """docs/MODELS.md's "A new ansatz" Python snippet runs as written (its imports included)."""
    from qdrl_torchrl.models import circuits

    code = _python_block_after((REPO / "docs" / "MODELS.md").read_text(), "In Python, one function call:")
    namespace: dict = {}
    try:
        exec(compile(code, "docs/MODELS.md", "exec"), namespace)
        assert namespace["net"].spec.name == "ring_yz" and namespace["net"].spec.n_layers == 8
    finally:
        circuits._REGISTRY.pop("ring_yz", None)  # the snippet registers it for this process


def test_the_own_env_example_needs_learning_to_solve():
    """docs/TRAINING.md's own env: no policy that ignores the observation (what an untrained
    network's greedy choice tends to be) reaches the example's threshold over 10 evaluation
    episodes; the policy that reads it does."""
    import numpy as np

    text = (REPO / "docs" / "TRAINING.md").read_text()
    (code,) = [b for b in re.findall(r"```python\n(.*?)```", text, re.DOTALL) if "class Corridor" in b]
    code = code.replace('gym.register("MyCorridor-v0", entry_point=Corridor)', "")  # the class only
    namespace: dict = {}
    exec(compile(code, "docs/TRAINING.md", "exec"), namespace)
    threshold = float(re.search(r"MyCorridor-v0 .*?env\.solved_threshold=([0-9.]+)", text, re.DOTALL)[1])

    def mean_return(policy) -> float:
        returns = []
        for seed in range(10):
            env = namespace["Corridor"]()
            obs, _ = env.reset(seed=seed)
            total, done = 0.0, False
            while not done:
                obs, reward, done, _, _ = env.step(policy(obs))
                total += reward
            returns.append(total)
        return float(np.mean(returns))

    assert mean_return(lambda obs: 0) < threshold and mean_return(lambda obs: 1) < threshold
    assert mean_return(lambda obs: int(obs[1] > 0)) > threshold


def test_the_papers_pqc3_cost_column_and_the_released_distribution_are_stated():
    from qdrl_torchrl.analysis.paper_results import paper_wallclock

    assert paper_wallclock("5x5", "pqc3", "L=26") == 994.0 and paper_wallclock("5x5", "pqc3", "L=8") == 361.0
    paper = (REPO / "docs" / "PAPER.md").read_text()
    assert "361 s to 994 s (PQC-3, 994 s at L=26)" in paper
    assert '"across four layers"; the distribution\n  here is the released code\'s' in paper
