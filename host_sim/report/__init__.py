"""``esostc report``, the code-generation report: its front door (gather it, check and write its folder),
handed on from the modules beside this one (``compose`` describes the parts)."""
from .compose import gather
from .page import INDEX, check_report_dir, render_html, report_names, write_report

__all__ = ["INDEX", "check_report_dir", "gather", "render_html", "report_names", "write_report"]
