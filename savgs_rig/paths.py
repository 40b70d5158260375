"""Where the repository's data lives (models/, meshes/, scenarios/), found once.

Imports nothing of the package: every layer may use it.
"""

from __future__ import annotations

from pathlib import Path

#: The repository (or source tree) holding ``savgs_rig/``, ``models/``, ``meshes/``.
REPO_ROOT = Path(__file__).resolve().parent.parent
