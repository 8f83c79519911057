"""The launch-free harness: scenarios, processes, the run monitor and the CLI."""
