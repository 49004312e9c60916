"""Errors the ``mtcm`` CLI reports as one clear line; here, apart from the modules that raise
them, so that the CLI catches them without importing torch."""


class WorkerDied(RuntimeError):
    """A worker process of ``run_protocol(jobs > 1)`` ended without a result: killed from
    outside, most often by the kernel's out-of-memory killer."""
