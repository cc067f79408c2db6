"""Reports: results.jsonl to tables, statistics, figures, markdown and HTML."""
