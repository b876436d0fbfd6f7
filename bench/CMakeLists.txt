# Google Benchmark programs: run by hand (see docs/benchmarks.md), never by ctest.
