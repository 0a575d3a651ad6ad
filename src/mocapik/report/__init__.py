"""Stage 6, report: a self-contained HTML file with the tables and figures."""
