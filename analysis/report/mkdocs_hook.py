"""mkdocs hook: fills ``<!-- cli-reference -->`` with :func:`analysis.report.cli_reference.markdown`
at build time, so the CLI reference is always the parsers' own."""

from __future__ import annotations

MARKER = "<!-- cli-reference -->"


def on_page_markdown(markdown, page, config, files):
    if MARKER not in markdown:
        return markdown
    import os
    import sys

    root = os.path.dirname(config["config_file_path"])
    if root not in sys.path:
        sys.path.insert(0, root)
    from analysis.report.cli_reference import markdown as reference

    return markdown.replace(MARKER, reference())
