# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Finished runs by key: an append-only JSON-lines file, one line a run.

Each line is ``{"key": Run.key(), "engine": "scalar"|"fast", "row": {...}}``.  A row is
reused only for the same key *and* engine (the fast engine agrees with the scalar loop within
1e-9 relative, not bit for bit).  Lines are appended and flushed as runs finish, so a study
that is interrupted keeps what it finished; a truncated or malformed line (a crash in the
middle of a write) is skipped and counted in :attr:`RunCache.skipped`.  Non-finite floats
(the indices of a diverged run) are stored as the strings ``"inf"``, ``"-inf"`` and
``"nan"`` so every line is strict JSON.
"""

import json
import math
import os
from typing import Any, Dict, Optional, Tuple, Union


def encode_value(value: Any) -> Any:
    """
    Encode a row value as strict JSON: non-finite floats become 'inf', '-inf' or 'nan'.

    Parameters
    ----------
    value : object
        A row value (a number, a string, ...).

    Returns
    -------
    object
        ``value``, or its string for a non-finite float.
    """
    if isinstance(value, float) and not math.isfinite(value):
        return 'nan' if math.isnan(value) else ('inf' if value > 0 else '-inf')
    return value


def decode_value(value: Any) -> Any:
    """
    Inverse of :func:`encode_value`.

    Parameters
    ----------
    value : object
        A value read from the file.

    Returns
    -------
    object
        ``value``, or the float of 'inf', '-inf' and 'nan'.
    """
    if isinstance(value, str) and value in ('inf', '-inf', 'nan'):
        return float(value)
    return value


class RunCache:
    """
    Rows of finished runs stored in ``path`` (a ``.jsonl`` file, created on first write).

    :meth:`get` looks a row up by (key, engine); :meth:`put` appends one.
    """

    def __init__(self, path: Union[str, 'os.PathLike[str]']) -> None:
        """
        Read the rows already in ``path`` (if it exists).

        Parameters
        ----------
        path : str or path-like
            The ``.jsonl`` file; malformed lines are skipped and counted in ``skipped``.
        """
        self.path = os.fspath(path)
        self.skipped = 0
        self._rows: Dict[Tuple[str, str], Dict[str, Any]] = {}
        self._load()

    def _load(self) -> None:
        if not os.path.exists(self.path):
            return
        with open(self.path, 'r', encoding='utf-8', errors='replace') as f:
            for line in f:
                try:
                    item = json.loads(line)
                    key = item['key']
                    engine = item['engine']
                    row = {k: decode_value(v) for k, v in item['row'].items()}
                except (ValueError, KeyError, TypeError, AttributeError):
                    self.skipped += 1
                    continue
                if not (isinstance(key, str) and isinstance(engine, str)):
                    self.skipped += 1
                    continue
                self._rows[(key, engine)] = row

    def __len__(self) -> int:
        return len(self._rows)

    def get(self, key: str, engine: str) -> Optional[Dict[str, Any]]:
        """
        Return the cached row of ``key`` run by ``engine``, or None.

        Parameters
        ----------
        key : str
            The run's key (``Run.key()``).
        engine : str
            'scalar' or 'fast'.

        Returns
        -------
        dict or None
            A copy of the row, or None when it is not cached.
        """
        row = self._rows.get((key, engine))
        return None if row is None else dict(row)

    def put(self, key: str, engine: str, row: Dict[str, Any]) -> None:
        """
        Store ``row`` for (``key``, ``engine``): appended to the file and flushed.

        Parameters
        ----------
        key : str
            The run's key (``Run.key()``).
        engine : str
            'scalar' or 'fast'.
        row : dict
            The run's result row (JSON-serialisable values; non-finite floats are encoded).

        Raises
        ------
        OSError
            The file cannot be written.
        """
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        line = json.dumps({'key': key, 'engine': engine,
                           'row': {k: encode_value(v) for k, v in row.items()}},
                          allow_nan=False)
        with open(self.path, 'a', encoding='utf-8') as f:
            if f.tell() > 0 and not self._ends_with_newline():
                f.write('\n')    # a torn last line stays on its own (and is skipped)
            f.write(line + '\n')
            f.flush()
        self._rows[(key, engine)] = dict(row)

    def _ends_with_newline(self) -> bool:
        with open(self.path, 'rb') as f:
            f.seek(-1, os.SEEK_END)
            return f.read(1) == b'\n'
