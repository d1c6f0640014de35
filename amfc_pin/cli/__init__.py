"""The ``amfc-pin`` command line: a thin layer over the studies, the reports and the benchmarks."""
