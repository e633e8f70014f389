"""Readers and writers of episode, ground-truth and prediction files (VLN-CE formats)."""
