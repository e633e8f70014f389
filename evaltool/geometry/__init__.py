"""Persistent geometric memory (BEV maps), candidates, planning; depends on observations and poses only."""
