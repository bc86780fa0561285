"""Python benchmarks: the Rust core against the straightforward numpy implementation."""
