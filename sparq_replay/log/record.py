"""A results folder's record of what was asked (a JSON file of settings): reused only with the same settings.

A folder asked again with other settings is refused with the settings that differ named, or with ``force``
emptied first (everything but its lock), so that ``--force`` means "replace" in every command.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sparq_replay.config import settings_diff
from sparq_replay.errors import SparqError
from sparq_replay.log import lock
from sparq_replay.log.atomic import write_json
from sparq_replay.log.manifest import now


class RecordError(SparqError):
    """A folder's record is unreadable, or holds other settings; the message names the problem in one line."""


def claim(folder: Path, record: str, settings: dict[str, Any], compared: Sequence[str], force: bool,
          what: str) -> None:
    """Write ``settings`` as ``folder/record``. If the folder holds a record whose ``compared`` settings differ:
    :class:`RecordError` naming them, or with ``force`` the folder emptied (but its lock) first."""
    meta = Path(folder) / record
    if meta.exists():
        try:
            old = json.loads(meta.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise RecordError(f"{meta} is unreadable: {err}") from err
        differ = settings_diff({k: old.get(k) for k in compared}, {k: settings[k] for k in compared})
        if differ and not force:
            raise RecordError(f"{folder} holds {what} of other settings ({'; '.join(differ)}); use another `out`, or "
                              "`force` to replace it")
        if differ:
            for child in Path(folder).iterdir():
                if child != lock.folder_lock(folder):
                    shutil.rmtree(child) if child.is_dir() else child.unlink()
    Path(folder).mkdir(parents=True, exist_ok=True)
    write_json(meta, {**settings, "updated": now()})
