"""The workspace and its records.

Episodes, goals, labels, comparisons, demonstrations; exact replay and frames.
"""
