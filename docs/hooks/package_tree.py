"""mkdocs hook: show the API reference the package as it is installed.

pyproject's ``package-dir`` maps ``quadsim.orchestrator`` to ``orchestrator/`` and so on, and the
package ``quadsim`` imports its sub-packages lazily, so griffe (mkdocstrings' reader) finds neither
``quadsim/orchestrator/`` on disk nor ``quadsim.orchestrator`` as an attribute. This hook builds a
tree of symbolic links laid out as the installed package (``quadsim/`` with ``orchestrator``,
``components``, ... beside its own files), in a temporary folder, and points the Python handler
at it. Nothing is copied and nothing is written into the repository.
"""

from __future__ import annotations

import hashlib
import sys
import tempfile
from pathlib import Path

from mkdocs.plugins import event_priority

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]


def package_tree(root: Path = ROOT) -> Path:
    """The folder holding ``quadsim/`` laid out as installed (symbolic links into ``root``)."""
    mapping = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-dir"]
    digest = hashlib.sha256(str(root).encode()).hexdigest()[:12]
    base = Path(tempfile.gettempdir()) / f"quadsim-api-tree-{digest}"
    for package, folder in sorted(mapping.items()):
        target = base.joinpath(*package.split("."))
        target.mkdir(parents=True, exist_ok=True)
        for link in target.iterdir():  # a file removed since the last build
            if link.is_symlink() and not link.exists():
                link.unlink()
        for item in (root / folder).iterdir():
            link = target / item.name
            if item.name == "__pycache__" or link.exists() and not link.is_symlink():
                continue
            if not link.is_symlink():
                link.symlink_to(item)
    return base


@event_priority(100)  # before mkdocstrings reads its handler options
def on_config(config, **kwargs):  # noqa: ARG001 (mkdocs passes keywords)
    handler = config.plugins["mkdocstrings"].config["handlers"]["python"]
    handler["paths"] = [str(package_tree())]
    return config
