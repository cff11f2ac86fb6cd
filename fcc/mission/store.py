"""The accepted mission on disk: ``<state_dir>/mission.json``.

Written atomically (temp file in the same folder, fsync, rename; DESIGN.md
'Persistence'), so a crash or a kill during a save leaves either the old
file or the new one, never half of one. Read once at start. A file that
cannot be read, does not parse, or holds an item the validator refuses is
reported on stderr and ignored: the FCC starts with an empty mission rather
than not at all, and never flies an item that did not pass ``validate``.

Format: ``{"version": N, "items": [MissionItem.as_dict(), ...]}``; NaN
parameters (e.g. yaw 'keep heading') are written as JSON ``NaN``, which
Python's json reads back.
"""
from __future__ import annotations

import json
import os
import sys
import tempfile

from fcc.mission.validate import ACCEPTED, validate
from vocab.mission_items import MissionItem


class MissionStore:
    def __init__(self, path: str):
        self.path = path

    def load(self) -> tuple[tuple[MissionItem, ...], int]:
        """(items, version) from disk; ((), 0) when there is none or it is unusable."""
        if not os.path.exists(self.path):
            return (), 0
        try:
            with open(self.path) as f:
                data = json.load(f)
            items = tuple(MissionItem(**d) for d in data["items"])
            version = int(data["version"])
            self._check(items)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f"fcc: warning: ignoring stored mission {self.path}: {exc}", file=sys.stderr)
            return (), 0
        return items, version

    @staticmethod
    def _check(items) -> None:
        for index, item in enumerate(items):
            if item.seq != index:
                raise ValueError(f"item {index} has seq {item.seq}")
            result = validate(item, len(items))
            if result != ACCEPTED:
                raise ValueError(f"item {index} refused (MAV_MISSION_RESULT {result})")

    def save(self, items, version: int) -> None:
        """Replace the stored mission; raises OSError when the disk refuses."""
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".mission-", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump({"version": version, "items": [item.as_dict() for item in items]}, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except OSError:
            os.unlink(tmp)
            raise
