# Cross-module tests, golden images and benchmarks.
