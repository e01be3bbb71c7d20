"""The results pages and README's numbers, generated from stored runs (``python -m
analysis.report``): every measured number in the docs comes from here, never typed."""
