"""Reports: atomic CSV and PNG files, figures, printed tables, progress on stderr."""
