"""Statistics, figures and reports from cosim result tables.

This package reads result tables (Parquet or CSV) only. Of ``cosim`` it imports nothing but the column
names in :mod:`cosim.schema` and the JSON writer :mod:`cosim.jsonio` (standard library only). Installed as
``cosim.analysis``; its modules import each other relatively, so a checkout can also import it as ``analysis``.
"""

from .errors import ReportError

__all__ = ["ReportError"]
