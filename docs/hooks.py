"""MkDocs hook: show the Sphinx roles of the package's docstrings as code.

The docstrings write ``:func:`simulate``` and ``:class:`~.policies.Policy```; mkdocstrings
renders the role's name as text before the code span. This drops the role and, as Sphinx
does, shows a name with a leading ``~`` by its last part and one with leading dots without
them.
"""

import re

_ROLE = re.compile(r":(?:mod|func|class|meth|attr|data|obj|exc|const):<code>([^<]*)</code>")


def _name(m: re.Match) -> str:
    name = m.group(1)
    if name.startswith("~"):
        name = name[1:].rsplit(".", 1)[-1]
    return f"<code>{name.lstrip('.')}</code>"


def on_page_content(html: str, **kwargs) -> str:
    return _ROLE.sub(_name, html)
