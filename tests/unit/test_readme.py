"""The README and the docs it points to: set-up commands, size, links, examples, config keys, citations.

The README stays short (at most 12 KB) and opens with the two set-up commands CI runs; the
guides live in ``docs/``. The Python examples of the library guide run as written, the
configuration reference lists every key of :class:`rmpf_link.config.Config`, and nothing in the
package, the simulators, the benchmarks or the docs cites a document outside the repository.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
LIBRARY_GUIDE = ROOT / "docs" / "library.md"
CONFIG_REFERENCE = ROOT / "docs" / "configuration.md"
README_MAX_BYTES = 12 * 1024

# Where the repository must stand on its own, and what citing an outside document looks like.
CITATION_ROOTS = ("rmpf_link", "sim", "bench", "docs", "README.md")
OUTSIDE_CITATIONS = re.compile(r"REFERENCE|rmpf-paper|\.\./shared")


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_python_examples_run(monkeypatch):
    """Every Python block of the library guide (and of the README, if it has any) runs as written."""
    monkeypatch.chdir(ROOT)
    guide = LIBRARY_GUIDE.read_text()
    blocks = [(LIBRARY_GUIDE.name, code) for code in _python_blocks(guide)]
    assert blocks, "docs/library.md has no Python example"
    blocks += [("README.md", code) for code in _python_blocks(README)]
    for name, code in blocks:
        exec(compile(code, name, "exec"), {})


def test_readme_opens_with_the_two_setup_commands():
    first_block = re.search(r"```\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert len(first_block) == 2
    install_run, install_test = first_block
    assert install_run.startswith("python3 -m venv .venv && . .venv/bin/activate && pip install -e . && rmpf-")
    assert install_test == "python3 -m venv .venv && . .venv/bin/activate && pip install -e '.[test]' && pytest -n 3"


def test_readme_is_at_most_12_kb():
    size = len(README.encode("utf-8"))
    assert size <= README_MAX_BYTES, f"README.md is {size} bytes (> {README_MAX_BYTES}): move a section to docs/"


def test_readme_and_docs_links_resolve():
    """Every relative link of the README and of docs/*.md names a file that exists."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken = []
    for page in pages:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            path = (page.parent / target.split("#", 1)[0]).resolve()
            if not path.exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert broken == []


def test_readme_points_to_every_doc():
    missing = [p.name for p in sorted((ROOT / "docs").glob("*.md")) if f"docs/{p.name}" not in README]
    assert missing == [], f"README has no pointer to {missing}"


def test_every_config_key_is_in_the_reference():
    import dataclasses

    from rmpf_link.config import Config

    def keys(obj, prefix):
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                yield from keys(v, f"{prefix}{f.name}.")
            else:
                yield f"{prefix}{f.name}"

    reference = CONFIG_REFERENCE.read_text()
    missing = [k for k in keys(Config(), "") if f"`{k}`" not in reference]
    assert missing == [], f"docs/configuration.md lacks {missing} (regenerate it)"


def _text_files():
    for root in CITATION_ROOTS:
        path = ROOT / root
        files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        for f in files:
            if "__pycache__" in f.parts:
                continue
            try:
                yield f, f.read_text(encoding="utf-8")
            except UnicodeDecodeError:  # images and other binary files
                continue


def test_no_citation_outside_the_repository():
    """Comments and docs cite the paper's sections and equations, never a document outside the repo."""
    hits = [
        f"{f.relative_to(ROOT)}:{n}: {line.strip()}"
        for f, text in _text_files()
        for n, line in enumerate(text.splitlines(), 1)
        if OUTSIDE_CITATIONS.search(line)
    ]
    assert hits == [], "cite the paper's sections and equation numbers instead:\n" + "\n".join(hits)
