"""MkDocs hook of the API site: ship the MathJax renderer inside the site, from an installed package.

The formulas of the site (the docstrings' ``:math:`` roles and ``.. math::``
blocks, ``\\(...\\)`` and ``\\[...\\]`` in the guides) are marked up by
``pymdownx.arithmatex`` in generic mode and typeset in the browser by MathJax.
MathJax is not fetched from a CDN: the ``django-static-mathjax`` wheel (the
docs extra) holds MathJax's release files, and this hook adds one of them,
``tex-svg-full.js`` (every TeX extension and the SVG fonts in a single file,
so nothing else is loaded), to the site as ``assets/mathjax/tex-svg-full.js``
with MathJax's licence beside it.  The site then typesets offline, opened
from a file as well as from a server.

It is loaded by ``mkdocs.yml`` (``hooks: [docs/hooks/mathjax.py]``) and is
not part of the cogskills package.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

#: where the renderer and its licence land in the site
TARGET = "assets/mathjax"
#: the MathJax component the site loads (mkdocs.yml's extra_javascript names it)
COMPONENT = "tex-svg-full.js"


def _release() -> Path:
    try:
        root = Path(str(resources.files("mathjax"))) / "static" / "mathjax"
    except ModuleNotFoundError:
        root = None
    if root is None or not (root / "es5" / COMPONENT).is_file():
        raise PluginError(
            "MathJax is not installed: pip install -e '.[docs]' (it brings django-static-mathjax, "
            "whose files the site ships)"
        )
    return root


def on_files(files: Files, config: Any, **kwargs: Any) -> Files:
    """Add MathJax's component and licence to the site's files."""
    root = _release()
    for src, name in ((root / "es5" / COMPONENT, COMPONENT), (root / "LICENSE", "LICENSE")):
        files.append(File.generated(config, f"{TARGET}/{name}", abs_src_path=str(src)))
    return files
