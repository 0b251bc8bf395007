"""Every file of the project that the docs, docstrings, comments and benchmarks name by its path exists.

Oracle: the file system of the checkout. A path is a run of ``tests/``, ``benchmarks/``, ``examples/``,
``docs/`` or ``pneumanip/`` followed by a file name with one of the project's extensions.
"""

import re
from pathlib import Path

ROOT = Path(__file__).parents[1]
NAMED = re.compile(r"\b((?:tests|benchmarks|examples|docs|pneumanip)/[A-Za-z0-9_./-]+\.(?:py|md|toml|xml|csv|json|png))")
WHERE = ("README.md", "CHANGELOG.md", "mkdocs.yml", "Makefile", "pneumanip", "docs", "benchmarks", "examples")


def named_paths() -> dict[str, set[str]]:
    """path -> the files that name it."""
    out: dict[str, set[str]] = {}
    for place in WHERE:
        base = ROOT / place
        for f in [base] if base.is_file() else sorted(base.rglob("*")):
            if f.suffix not in {".py", ".md", ".toml", ".yml", ""} or not f.is_file() or "__pycache__" in f.parts:
                continue
            for path in NAMED.findall(f.read_text(errors="replace")):
                out.setdefault(path, set()).add(str(f.relative_to(ROOT)))
    return out


def test_every_named_path_exists():
    named = named_paths()
    assert len(named) > 50  # the scan sees the project's references (about 150)
    missing = {p: sorted(by) for p, by in named.items() if not (ROOT / p).exists()}
    assert not missing, f"named but not there: {missing}"


def test_tests_in_the_package_folders_find_the_repository_two_levels_up():
    """``tests/<package>/test_x.py``: ``Path(__file__).parents[1]`` is ``tests/``, not the repository."""
    wrong = [str(f.relative_to(ROOT)) for f in sorted((ROOT / "tests").glob("*/*.py"))
             if "Path(__file__).parents[1]" in f.read_text() or "Path(__file__).resolve().parents[1]" in f.read_text()]
    assert not wrong, f"these take tests/ for the repository: {wrong}"
