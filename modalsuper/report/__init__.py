"""Outputs: figures, VTU files, the Markdown/HTML report.

- `modalsuper.report.plot`: matplotlib figures (matplotlib imported by this
  module only; import it explicitly).
- `modalsuper.report.vtu`: mode shapes for ParaView.
- `modalsuper.report.markdown`: the demo report as Markdown and HTML.
"""

from .markdown import demo_markdown, markdown_to_html, write_report
from .vtu import write_modes_vtu

__all__ = ["write_modes_vtu", "demo_markdown", "markdown_to_html", "write_report"]
