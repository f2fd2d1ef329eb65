"""The HTML side of the reports: one jinja2 environment (autoescaped) and one stylesheet.

Every page is written from a template in ``cogskills/reports/templates``;
every value that comes from data is escaped by jinja2's autoescaping.  The
pages load nothing from the network: the stylesheet is either inlined or
written beside the page (:func:`page_stylesheet`).
"""

from __future__ import annotations

from functools import lru_cache

import jinja2

__all__ = ["page_stylesheet", "template_env"]


@lru_cache(maxsize=1)
def template_env() -> jinja2.Environment:
    """The jinja2 environment of the report templates (autoescaped, strict about undefined names)."""
    return jinja2.Environment(
        loader=jinja2.PackageLoader("cogskills.reports", "templates"),
        autoescape=jinja2.select_autoescape(("html", "j2")),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def page_stylesheet() -> str:
    """The stylesheet every report page uses (offline, no web fonts, light and dark themes)."""
    env = template_env()
    source: str = env.loader.get_source(env, "report.css")[0]  # type: ignore[union-attr]
    return source
