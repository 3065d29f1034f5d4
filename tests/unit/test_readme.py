"""The README's Python examples run as written; its set-up commands stay the two required ones."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()


def test_python_examples_run(monkeypatch):
    monkeypatch.chdir(ROOT)
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


def test_readme_opens_with_the_two_setup_commands():
    first_block = re.search(r"```\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert len(first_block) == 2
    install_run, install_test = first_block
    assert install_run.startswith("python3 -m venv .venv && . .venv/bin/activate && pip install -e . && rmpf-")
    assert install_test == "python3 -m venv .venv && . .venv/bin/activate && pip install -e '.[test]' && pytest"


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

    missing = [k for k in keys(Config(), "") if f"`{k}`" not in README]
    assert missing == [], f"README configuration reference lacks {missing} (regenerate it)"
