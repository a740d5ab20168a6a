"""Statistics, figures and reports from cosim result tables.

This package reads result tables (Parquet or CSV) only. Of ``cosim`` it imports nothing but the column
names in :mod:`cosim.schema`.
"""

from .errors import ReportError

__all__ = ["ReportError"]
