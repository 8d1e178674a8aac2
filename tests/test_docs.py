"""The documentation: every example in docs/ runs as written, the README's own-model EKF tracks its cart,
and the API reference with the tutorials builds with pdoc without a single warning."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import reference

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TOPICS = ("models", "filters", "kinematics", "positioning", "localization", "slam", "evaluation")
EXAMPLES = [
    (page.name, i, block)
    for page in sorted(DOCS.glob("*.md"))
    for i, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S))
]


def test_every_topic_has_a_page_with_an_example():
    assert {name for name, _, _ in EXAMPLES} >= {f"{t}.md" for t in TOPICS}
    for topic in TOPICS:
        stub = DOCS / "tutorials" / f"{topic}.py"
        assert stub.read_text().strip() == f'""".. include:: ../{topic}.md"""'


@pytest.mark.parametrize("name, index, block", EXAMPLES, ids=[f"{n}-{i}" for n, i, _ in EXAMPLES])
def test_docs_example_runs(name, index, block, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(block, f"docs/{name} python block {index + 1}", "exec"), {"__name__": "__docs__"})


def test_the_readme_shows_an_ekf_for_a_users_own_1d_model(tmp_path, monkeypatch, capsys):
    text = (ROOT / "README.md").read_text()
    section = text[text.index("### Bring your own model") :]
    block = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    assert "lm.FunctionModel(" in block and "lm.EKF(" in block
    monkeypatch.chdir(tmp_path)
    scope = {"__name__": "__readme__"}
    exec(compile(block, "README.md own-model block", "exec"), scope)
    ekf, x_true = scope["ekf"], scope["x_true"]
    sigma = np.sqrt(ekf.P[0, 0])
    assert abs(ekf.x[0] - x_true) < 4 * sigma and sigma < 0.1  # the filter's own 4-sigma bound
    assert "x = " in capsys.readouterr().out


def _build():
    spec = importlib.util.spec_from_file_location("docs_build", DOCS / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_reference_and_tutorials_build_without_warnings(tmp_path):
    reference("pdoc")
    out = tmp_path / "site"
    problems = _build().build(out)
    assert problems == []
    for topic in TOPICS:
        page = (out / "tutorials" / f"{topic}.html").read_text()
        heading = (DOCS / f"{topic}.md").read_text().splitlines()[0].lstrip("# ")
        assert f">{heading}" in page, topic
        assert "<pre" in page  # its example
    assert (out / "locmap" / "estimation" / "pf.html").is_file()
    assert 'href="../locmap/estimation/ekf.html"' in (out / "tutorials" / "filters.html").read_text()


def test_the_build_reports_a_warning(tmp_path, monkeypatch):
    """The check can fail: an include pdoc cannot find is a warning the build returns."""
    reference("pdoc")
    pkg = tmp_path / "broken_tutorials"
    pkg.mkdir()
    (pkg / "__init__.py").write_text('""".. include:: ../missing.md"""\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    problems = _build().build(tmp_path / "site", ["broken_tutorials"])
    assert any("Cannot include '../missing.md'" in p for p in problems), problems
