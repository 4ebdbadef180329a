"""An env that lives in a thread of its own, so that its step can run while the learner updates.

MuJoCo's physics, its EGL rendering and OpenCV's saliency all release the GIL, so a step in this
thread really runs beside a PyTorch update in the main thread. The env is built inside the thread
because an EGL context can be current in only one thread. Every call goes through that thread;
`step_async` / `step_wait` split a step so that other work can run in between.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np

from dcct.errors import DcctError


class ThreadedEnv:
    """Forwards every attribute and method call to an env owned by one worker thread."""

    def __init__(self, make: Callable[[], Any]):
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dcct-env")
        self._pending: Future[tuple[Any, ...]] | None = None
        self._env = self._pool.submit(make).result()

    def _run(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        if self._pending is not None:
            raise DcctError("the env is still stepping; call step_wait() before anything else")
        return self._pool.submit(fn, *args, **kwargs).result()

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        attr = self._run(getattr, self._env, name)
        if callable(attr):
            return lambda *args, **kwargs: self._run(attr, *args, **kwargs)
        return attr

    def step(self, action: np.ndarray) -> tuple[Any, ...]:
        result: tuple[Any, ...] = self._run(self._env.step, action)
        return result

    def step_async(self, action: np.ndarray) -> None:
        """Start `step(action)` in the env's thread and return at once."""
        if self._pending is not None:
            raise DcctError("step_async() twice without step_wait(); wait for the first step")
        self._pending = self._pool.submit(self._env.step, action)

    def step_wait(self) -> tuple[Any, ...]:
        """The result of the step `step_async` started (its exception, if it raised)."""
        if self._pending is None:
            raise DcctError("step_wait() without step_async(); start a step first")
        pending, self._pending = self._pending, None
        return pending.result()

    def close(self) -> None:
        if self._pending is not None:
            self._pending.exception()  # let a running step finish before the env goes away
            self._pending = None
        try:
            self._pool.submit(self._env.close).result()
        finally:
            self._pool.shutdown(wait=True)
