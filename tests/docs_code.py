"""The example scripts of docs/: each a ```python block whose first line names it, run by the tests."""

from __future__ import annotations

import re
from pathlib import Path

DOCS = Path(__file__).parent.parent / "docs"


def docs_script(page: str, name: str, folder: Path) -> Path:
    """The block of docs/`page` that starts `# name:`, written to `folder/name` to run as a file."""
    blocks = re.findall(r"```python\n(.*?)```\n", (DOCS / page).read_text(), flags=re.S)
    found = [b for b in blocks if b.startswith(f"# {name}:")]
    assert len(found) == 1, f"docs/{page} should hold one ```python block starting '# {name}:', found {len(found)}"
    path = folder / name
    path.write_text(found[0])
    return path
