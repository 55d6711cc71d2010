"""The README: its results block is what scripts/readme_results.py prints for the committed
metrics, it stays short, its local links resolve and it links every page under docs/."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
SCRIPT = ROOT / "scripts" / "readme_results.py"
METRICS = ROOT / "reports" / "metrics.json"
# Markdown links and images: [text](target) / ![alt](target).
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
TRANSITION = re.compile(r"[0-9][0-9.]* *→ *[0-9]")


def _script():
    spec = importlib.util.spec_from_file_location("readme_results", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=ROOT, capture_output=True, text=True)


def _local_links(text: str) -> list[str]:
    targets = [t for t in LINK.findall(text) if not re.match(r"^[a-z][a-z0-9+.-]*:", t)]
    return [t.split("#", 1)[0] for t in targets if t.split("#", 1)[0]]


def test_results_block_equals_the_scripts_output():
    rr = _script()
    block = rr.read_block(README.read_text())
    assert block is not None, "README.md has no results block"
    assert block == _run().stdout.strip("\n")
    assert _run("--check", "README.md").returncode == 0


def test_check_fails_on_a_stale_block_and_write_repairs_it(tmp_path):
    rr = _script()
    readme = tmp_path / "README.md"
    stale = README.read_text().replace("| `lidar` |", "| `lidar` (stale) |", 1)
    assert stale != README.read_text()
    readme.write_text(stale)
    assert _run("--check", str(readme)).returncode == 1
    assert _run("--write", str(readme)).returncode == 0
    assert _run("--check", str(readme)).returncode == 0
    assert readme.read_text() == README.read_text()
    readme.write_text("no markers here\n")
    assert _run("--check", str(readme)).returncode == 1
    with pytest.raises(ValueError):
        rr.write_block("no markers", "table")


def test_table_follows_the_metrics(tmp_path):
    rr = _script()
    metrics = {"drives": {"lidar": {"street_accuracy": 0.5, "recall1_5m": 0.25, "med_m": 12.345}},
               "drives_tracked": {}}
    table = rr.table(metrics).splitlines()
    assert len(table) == 3  # header, rule, the one mode present
    assert table[2].split(" | ")[2:] == ["0.500", "0.250", "12.35 m", "–", "– |"]


def test_readme_is_short():
    assert len(README.read_text().splitlines()) <= 250


def test_every_docs_page_is_linked_and_every_local_link_exists():
    text = README.read_text()
    links = _local_links(text)
    assert links, "no local links found"
    missing = [t for t in links if not (ROOT / t).exists()]
    assert not missing, f"README links to missing files: {missing}"
    linked = {(ROOT / t).resolve() for t in links}
    pages = sorted((ROOT / "docs").glob("*.md"))
    assert pages, "docs/ has no pages"
    unlinked = [p.name for p in pages if p.resolve() not in linked]
    assert not unlinked, f"docs pages not linked from README.md: {unlinked}"


def test_docs_links_resolve():
    for page in sorted((ROOT / "docs").glob("*.md")):
        missing = [t for t in _local_links(page.read_text()) if not (page.parent / t).exists()]
        assert not missing, f"{page.name} links to missing files: {missing}"


def test_readme_has_few_before_after_figures():
    lines = [line for line in README.read_text().splitlines() if TRANSITION.search(line)]
    assert len(lines) <= 3, lines
