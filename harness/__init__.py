"""rtbench harness: scene model, converters, renderer adapters, metrics, suite runner and report."""

__version__ = "0.1.0"
