"""The tools around the library.

The command line, the comparison study, its analysis, the figures and the benchmarks.
"""
