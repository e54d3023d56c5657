"""The README's and the docs' generated tables equal what the committed JSON results say (sim_bridge.doc_tables)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sim_bridge.doc_tables import BLOCKS, ROOT, update


def test_committed_tables_match_their_json() -> None:
    assert update(ROOT, check=True) == [], "run python -m sim_bridge.doc_tables and commit the tables"
    readme = (ROOT / "README.md").read_text()
    assert "<!-- headline:begin -->" in readme  # the README's headline is one of the generated blocks
    assert len(readme.splitlines()) <= 250


def _copy(tmp_path: Path) -> Path:
    for block in BLOCKS:
        for rel in (block.markdown, block.source):
            if (ROOT / rel).is_file():
                (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(ROOT / rel, tmp_path / rel)
    return tmp_path


def test_a_hand_edited_table_is_found_and_regenerated(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    readme = root / "README.md"
    text = readme.read_text()
    begin = "<!-- headline:begin -->"
    head, rest = text.split(begin, 1)
    readme.write_text(head + begin + "\n| full | 99.9 [99.0, 100.0] |" + rest.split("\n", 1)[1])
    assert "README.md:headline" in update(root, check=True)
    assert "README.md:headline" in update(root)  # rewrites it ...
    assert update(root, check=True) == []  # ... to what the JSON says
    assert readme.read_text() == text


def test_a_block_without_its_json_is_an_error(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    (root / "docs" / "report" / "report.json").unlink()
    with pytest.raises(FileNotFoundError, match="report.json"):
        update(root, check=True)
