import ctypes

import pytest

from evaltool.runs import allocator


def test_off_leaves_the_allocator_alone(monkeypatch):
    monkeypatch.setattr(allocator, "_applied", None)
    assert allocator.keep_freed_memory(False) is False
    assert allocator._applied is None  # never called mallopt


@pytest.mark.skipif(not allocator._glibc(), reason="glibc's mallopt only")
def test_on_glibc_the_thresholds_are_raised_once(monkeypatch):
    monkeypatch.setattr(allocator, "_applied", None)
    calls = []
    real = ctypes.CDLL(None).mallopt

    class Libc:  # the real mallopt, its calls counted
        @property
        def mallopt(self):
            def counted(param, value):
                calls.append((param, value))
                return real(param, value)
            counted.argtypes = counted.restype = None
            return counted

    monkeypatch.setattr(allocator.ctypes, "CDLL", lambda name: Libc())
    assert allocator.keep_freed_memory() is True
    assert allocator.keep_freed_memory() is True
    assert calls == [(-3, allocator.MMAP_THRESHOLD), (-1, allocator.TRIM_THRESHOLD)]
