"""``python -m ddgc_bench`` = the ``ddgc-bench`` command."""

from ddgc_bench.cli.main import main

main()
