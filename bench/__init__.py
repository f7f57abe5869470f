"""bestiary benchmarks: each prints JSON lines; `make bench` runs them all."""
