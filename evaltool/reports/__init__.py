"""Reports: formatting saved results as terminal tables, JSON, CSV, Markdown and LaTeX."""
