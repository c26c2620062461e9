"""Reading the project's JSON and YAML files with errors that name the file."""
from __future__ import annotations

import json
from pathlib import Path

import yaml


def read_document(path, error: type, kind: str):
    """Parse `path` (JSON if it ends in .json, YAML otherwise).

    Raises `error` (a ValueError subclass) saying "<path>: <kind> not found" or "<path>: not
    valid JSON/YAML (...)".
    """
    path = Path(path)
    is_json = path.suffix == '.json'
    try:
        text = path.read_text()
        return json.loads(text) if is_json else yaml.safe_load(text)
    except FileNotFoundError:
        raise error(f'{path}: {kind} not found') from None
    except (json.JSONDecodeError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise error(f'{path}: not valid {"JSON" if is_json else "YAML"} ({exc})') from None
