"""Reading a measured road profile: a CSV file of height over distance or time.

The file (``road: {type: profile, file: PATH}``) is data, read with the ``csv``
module (nothing in it can run code) by the package's one text reader
(``savgs_rig.yaml_input.read_text``: regular files only, UTF-8, its size capped at
:data:`MAX_PROFILE_BYTES` before reading). Its form:

* optional leading comment lines starting with ``#`` (what the profile is, its
  source) and blank lines;
* a header of two columns naming their units: ``x_m,z_m`` (height [m] over
  distance [m]) or ``t_s,z_m`` (height [m] over time [s]);
* at least 2 and at most :data:`MAX_PROFILE_SAMPLES` rows of two finite numbers,
  the first strictly increasing.

Anything else is refused with a :class:`ScenarioError` naming the file and the line.
"""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from savgs_rig.errors import ScenarioError
from savgs_rig.yaml_input import quote, read_text, source_name

#: Size cap of a profile file [bytes]: 4 MiB, about 200,000 rows of two numbers
#: (a 2 km road at 1 cm, or 200 s at 1 kHz).
MAX_PROFILE_BYTES = 4 * 1024**2
#: Most samples a profile may have [-].
MAX_PROFILE_SAMPLES = 200_000
#: The header's first column and what the samples are over.
ABSCISSA_COLUMNS = {"x_m": "distance", "t_s": "time"}
HEIGHT_COLUMN = "z_m"


@dataclass(frozen=True, eq=False)
class RoadProfileFile:
    """A profile file as read.

    Attributes
    ----------
    path : str  The path read.
    sha256 : str  SHA-256 of the file's bytes (hex).
    over : str  ``"distance"`` (``x_m``) or ``"time"`` (``t_s``).
    abscissa : ndarray  x_i [m] or t_i [s].
    heights : ndarray  z_i [m].
    """

    path: str
    sha256: str
    over: str
    abscissa: np.ndarray
    heights: np.ndarray

    @property
    def name(self) -> str:
        """The file's name (without its folder)."""
        return Path(self.path).name

    @property
    def samples(self) -> int:
        return int(self.abscissa.size)


def _number(text: str, column: str, src: str, line: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ScenarioError(f"{src}: line {line}: {column} {quote(text)} is not a "
                            f"number") from None
    if not math.isfinite(value):
        raise ScenarioError(f"{src}: line {line}: {column} {quote(text)} is not finite")
    return value


def read_road_profile(path: str | Path) -> RoadProfileFile:
    """Read and check a road profile CSV file (see the module's docstring).

    Raises
    ------
    ScenarioError
        One line naming the file (and the line of the file where one is at fault).
    """
    src = source_name(path)
    text = read_text(path, error=ScenarioError, kind="road profile",
                     max_bytes=MAX_PROFILE_BYTES)
    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    lines = text.splitlines()
    first = 0
    while first < len(lines) and (not lines[first].strip()
                                  or lines[first].lstrip().startswith("#")):
        first += 1
    if first == len(lines):
        raise ScenarioError(f"{src}: no header (expected x_m,z_m or t_s,z_m)")
    rows = csv.reader(lines[first:], strict=True)
    try:
        header = [c.strip() for c in next(rows)]
    except csv.Error as exc:
        raise ScenarioError(f"{src}: line {first + 1}: not CSV ({exc})") from None
    if len(header) != 2 or header[0] not in ABSCISSA_COLUMNS or header[1] != HEIGHT_COLUMN:
        raise ScenarioError(f"{src}: line {first + 1}: header {quote(','.join(header))}; "
                            f"expected x_m,z_m (height over distance) or t_s,z_m (height "
                            f"over time)")
    col_x = header[0]
    xs: list[float] = []
    zs: list[float] = []
    line = first + 1
    try:
        for line, row in enumerate(rows, start=first + 2):
            if not row or (len(row) == 1 and not row[0].strip()):
                continue  # a blank line
            if len(row) != 2:
                raise ScenarioError(f"{src}: line {line}: {len(row)} fields, expected 2 "
                                    f"({col_x},{HEIGHT_COLUMN})")
            if len(xs) == MAX_PROFILE_SAMPLES:
                raise ScenarioError(f"{src}: more than the {MAX_PROFILE_SAMPLES} samples a "
                                    f"road profile may have")
            x = _number(row[0].strip(), col_x, src, line)
            z = _number(row[1].strip(), HEIGHT_COLUMN, src, line)
            if xs and not x > xs[-1]:
                raise ScenarioError(f"{src}: line {line}: {col_x} {x:g} does not increase "
                                    f"(previous {xs[-1]:g}); the samples must be in strictly "
                                    f"increasing {col_x}")
            xs.append(x)
            zs.append(z)
    except csv.Error as exc:
        raise ScenarioError(f"{src}: line {line + 1}: not CSV ({exc})") from None
    if len(xs) < 2:
        raise ScenarioError(f"{src}: {len(xs)} sample{'s' if len(xs) != 1 else ''}; a road "
                            f"profile needs at least 2")
    return RoadProfileFile(path=str(path), sha256=sha, over=ABSCISSA_COLUMNS[col_x],
                           abscissa=np.array(xs), heights=np.array(zs))
