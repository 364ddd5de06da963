"""The outcome rates an evaluation reports: the keys of ``eval.json`` (and of each summary in
it) that :mod:`rmpl.eval` writes and :mod:`rmpl.report` reads. No imports, so that the report
can name them without loading torch."""

RATES = ("success_rate", "near_goal_rate", "failure_rate", "collision_rate")
