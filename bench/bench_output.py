"""The one way a benchmark reports: its figures as JSON, to the file `--json` names and to
stdout (a summary of them, where the whole is too long to read)."""

from __future__ import annotations

import json
from pathlib import Path


def write_figures(path: Path | None, figures: dict, shown: dict | None = None) -> None:
    text = json.dumps(figures, indent=2) + '\n'
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    print(text if shown is None else json.dumps(shown, indent=2), end='' if shown is None
          else '\n', flush=True)
