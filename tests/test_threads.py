"""The thread count is measured once per machine and then reused, so results do not drift."""
import json

import torch

from tvad_mini import threads


def test_measured_once_then_read(monkeypatch, tmp_path):
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path))
    monkeypatch.setattr(torch, "get_num_threads", lambda: 2)
    calls = []
    monkeypatch.setattr(threads, "time_passes", lambda n: calls.append(n) or {1: 0.5, 2: 1.0}[n])
    threads.fastest_num_threads.cache_clear()
    try:
        assert threads.fastest_num_threads() == 1 and calls == [1, 2]
        stored = json.loads((tmp_path / "threads.json").read_text())
        assert list(stored.values()) == [1]
        threads.fastest_num_threads.cache_clear()
        monkeypatch.setattr(threads, "time_passes", lambda n: {1: 9.0, 2: 1.0}[n])   # a busy moment would say 2
        assert threads.fastest_num_threads() == 1                                   # the machine's choice holds
        (tmp_path / "threads.json").write_text("not json")
        threads.fastest_num_threads.cache_clear()
        assert threads.fastest_num_threads() == 2                                   # unreadable: measured again
    finally:
        threads.fastest_num_threads.cache_clear()
