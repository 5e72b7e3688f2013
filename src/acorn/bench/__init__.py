"""Benchmarks behind ``acorn bench``; each module measures and prints ratios in one run."""
