"""Rule tests: each pins one rule of the method on data where a wrong rule gives another
answer (issue 14). mutmut's test selection names this folder, so a new file here is run
by ``bench/mutation.py`` without a selection change (which would reset every result)."""
