import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def small_replay_buffer(monkeypatch):
    """SAC's replay buffer at 2,000 transitions: the reference runs' 200,000 is allocated whole and
    saved in every checkpoint (about 260 MB in a short resume test), which only costs disk here."""
    import uavspoof_env.agents.train as train_module

    hyper = train_module._hyper

    def small(algo, *args, **kwargs):
        out = hyper(algo, *args, **kwargs)
        if "buffer_size" in out:
            out["buffer_size"] = 2_000
        return out

    monkeypatch.setattr(train_module, "_hyper", small)
