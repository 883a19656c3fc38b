"""What a run leaves behind: the per-tick log, its metrics (the ``--json`` schema) and the figures."""

from locoqp.reports.log import RunLog
from locoqp.reports.metrics import SCHEMA_VERSION, RunMetrics, compute_metrics

__all__ = ["RunLog", "RunMetrics", "SCHEMA_VERSION", "compute_metrics"]
