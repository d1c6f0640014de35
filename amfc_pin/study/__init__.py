"""Studies: one run and its description, the paper's study and its tables, the paper's numbers beside ours."""
