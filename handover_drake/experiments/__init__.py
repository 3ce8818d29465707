"""Experiment campaigns of Sec. 4 (Tables 1-5): trials, runners, failure causes, report."""
