"""Number formats of the emitted C (literal printing, operation rules, error analysis)."""
