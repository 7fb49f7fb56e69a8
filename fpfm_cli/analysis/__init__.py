"""From trace files to the paper's statistics, tables, figures and reports."""
