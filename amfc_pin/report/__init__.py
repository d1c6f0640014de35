"""Reports on disk: atomic CSV and PNG writes, the figures, progress lines, sweeps' files, the results page."""
