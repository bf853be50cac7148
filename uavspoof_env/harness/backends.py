"""Where the episodes of ``uavspoof reproduce`` and ``uavspoof evaluate`` run.

``executor(backend, workers, address)`` is a context manager giving an object with
``submit(fn, *args) -> concurrent.futures.Future``, so the commands collect results with
``as_completed`` whatever runs them:

- ``"process"``: this machine's process pool (:func:`uavspoof_env.harness.rollout.worker_pool`).
- ``"ray"``: each call is a Ray task, on a local Ray instance with ``workers`` CPUs, or on the
  cluster at ``address`` (``ray start --head`` prints it; ``"auto"`` finds a running one). A task
  whose worker dies is retried by Ray (``max_retries``); a task that raises is not retried, its
  error reaches the command. Every node needs this package installed (the tasks import it).

Ray is imported only by the ``"ray"`` backend (the ``ray`` extra).
"""

from __future__ import annotations

import contextlib

BACKENDS = ("process", "ray")
RAY_RETRIES = 3  # a worker killed mid-episode (node lost, OOM) reruns only that task


class _RayExecutor:
    def __init__(self, ray):
        self.ray = ray
        self._remote: dict = {}

    def submit(self, fn, *args):
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = self.ray.remote(max_retries=RAY_RETRIES, retry_exceptions=False)(fn)
        return remote.remote(*args).future()


@contextlib.contextmanager
def ray_session(address: str | None = None, num_cpus: int = 2):
    """The running Ray instance, else the cluster at ``address``, else a local instance with
    ``num_cpus`` CPUs; one this call started is shut down on leaving (Ctrl-C included: its tasks
    stop). A missing Ray is a ``ModuleNotFoundError`` the command line turns into the install hint."""
    import ray

    started = not ray.is_initialized()
    if started:
        local = {} if address else {"num_cpus": num_cpus}
        ray.init(address=address, include_dashboard=False, log_to_driver=False, **local)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


@contextlib.contextmanager
def ray_executor(workers: int = 2, address: str | None = None):
    """Ray tasks on the cluster at ``address``, or on a local instance with ``workers`` CPUs."""
    with ray_session(address, max(1, workers)) as ray:
        yield _RayExecutor(ray)


def executor(backend: str = "process", workers: int = 2, address: str | None = None):
    if backend == "process":
        if address is not None:
            raise ValueError(f"address: only the ray backend takes one, got {address!r} with backend {backend!r}")
        from uavspoof_env.harness.rollout import worker_pool

        return worker_pool(workers)
    if backend == "ray":
        return ray_executor(workers, address)
    raise ValueError(f"backend: must be one of {BACKENDS}, got {backend!r}")
