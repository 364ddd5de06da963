"""Study scripts behind the tables in docs/learning.md (each prints the command it ran)."""
