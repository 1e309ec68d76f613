"""The code-generation report of ``esostc report``: its front door (gather the report, check and write its
folder); the parts live in the modules beside this one."""
from .compose import INDEX, check_report_dir, gather, report_names, write_report

__all__ = ["INDEX", "check_report_dir", "gather", "report_names", "write_report"]
