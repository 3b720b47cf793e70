"""The README and the documentation site: the README's links and commands, its snippets, its
numbers, and the MkDocs build in strict mode (a broken link, anchor or reference fails)."""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
TEST_COMMAND = ('pip install torch==2.13.0 && pip install -e ".[dev,train,zoo,ray]" && '
                'python -m pytest -m "not slow" && NUMBA_DISABLE_JIT=1 python -m pytest -m nojit -q')


def _github_slug(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading (mkdocs.yml's toc slugify makes the same)."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(md: Path) -> set[str]:
    return {_github_slug(h) for h in re.findall(r"^#+ (.+)$", md.read_text(), re.M)}


def _relative_links(text: str) -> list[str]:
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    return [u for u in links if not re.match(r"[a-z]+:", u) and not u.startswith("#")]


def test_every_relative_link_of_the_readme_points_at_a_file_of_the_repository():
    links = _relative_links(README)
    assert len(links) >= 10  # the docs pages and the changelog
    for link in links:
        path, _, anchor = link.partition("#")
        target = ROOT / path
        assert target.is_file(), f"README.md links {link!r}: no such file"
        if anchor:
            assert anchor in _anchors(target), f"README.md links {link!r}: no such heading"


def test_the_readme_links_every_page_of_the_manual_and_the_changelog():
    links = {u.partition("#")[0] for u in _relative_links(README)}
    for page in ("getting-started", "simulator", "env", "controllers", "training", "reproduction",
                 "benchmark", "scaling", "hardening"):
        assert f"docs/{page}.md" in links, page
    assert "CHANGELOG.md" in links


def test_the_readme_states_the_test_command_that_ci_runs():
    assert f"```bash\n{TEST_COMMAND}\n```" in README
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    # verbatim, and a failure ends the script (set -e does not stop a failing && list, so the
    # docs step's status would be the script's)
    assert f"{TEST_COMMAND} || exit 1" in ci
    assert any(re.fullmatch(r'pip install -e "\.\[docs\]" && mkdocs build --strict -d \S+', line)
               for line in ci), "the CI does not build the docs in strict mode"


def test_the_readme_is_a_product_page_of_about_150_lines():
    assert len(README.splitlines()) <= 170


def test_every_number_of_the_readme_results_table_is_one_the_benchmark_states():
    section = README.split("## Results", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(rows) >= 4
    stated = "\n".join(p.read_text() for p in [ROOT / "docs" / "benchmark.md",
                                                ROOT / "docs" / "robustness.md"])
    for row in rows[1:]:
        for number in re.findall(r"(?<![\w.])\d+(?:\.\d+)?(?:e-\d+)?(?![\w.])", row):
            assert re.search(rf"(?<![\w.]){re.escape(number)}(?![\w])", stated), (number, row)


def _mkdocs_config() -> dict:
    yaml = pytest.importorskip("yaml", reason="pyyaml is not installed (the dev extra)")

    class Loader(yaml.SafeLoader):
        pass

    # mkdocs.yml names a Python function by tag (the toc's slugify); read it as nothing
    Loader.add_multi_constructor("tag:yaml.org,2002:python/", lambda loader, suffix, node: None)
    return yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=Loader)


def _pages(nav) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [p for item in nav for p in _pages(item)]
    if isinstance(nav, dict):
        return [p for v in nav.values() for p in _pages(v)]
    return []


def test_every_page_of_the_nav_exists():
    cfg = _mkdocs_config()
    docs = ROOT / cfg.get("docs_dir", "docs")
    pages = _pages(cfg["nav"])
    assert {"index.md", "getting-started.md", "simulator.md", "env.md", "controllers.md",
            "training.md", "reproduction.md", "benchmark.md", "scaling.md", "hardening.md",
            "changelog.md"} <= set(pages)
    assert len(pages) == len(set(pages))
    for page in pages:
        assert (docs / page).is_file(), f"mkdocs.yml's nav names {page}: no such file"


def test_the_changelog_page_includes_the_one_changelog():
    assert '--8<-- "CHANGELOG.md"' in (ROOT / "docs" / "changelog.md").read_text()


def test_mkdocs_build_strict(tmp_path):
    for module in ("mkdocs", "material", "mkdocstrings_handlers.python"):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not installed (the docs extra: pip install -e '.[docs]')")
    p = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-4000:]
    assert (tmp_path / "api" / "control.policies" / "index.html").is_file()
    assert "load_policy" in (tmp_path / "api" / "control.policies" / "index.html").read_text()


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_the_readme_python_snippets_run_outside_the_repository(tmp_path):
    blocks = _python_blocks(README)
    assert len(blocks) == 3  # the simulator, the env, a shipped controller
    for module in ("torch", "scipy"):  # the shipped table's weights and its k-d tree
        pytest.importorskip(module, reason=f"{module} is not installed (the train extra)")
    # one interpreter for the three (each is complete by itself): one start-up, one numba load
    p = subprocess.run([sys.executable, "-c", "\n".join(blocks)], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split()[-2] == "True", p.stdout  # the shipped policy lands on the orbit
