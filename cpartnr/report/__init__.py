"""Reports: results.jsonl to tables, statistics, figures, markdown and HTML.

For notebooks::

    from cpartnr.report import load_results, build_report
    df = load_results("runs/ablation")          # one row per episode x condition x agents
    build_report("runs/ablation")               # -> runs/ablation/report/report.html
"""

from cpartnr.report.load import load_results
from cpartnr.report.render import build_report

__all__ = ["build_report", "load_results"]
