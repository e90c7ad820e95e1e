"""The registry of tasks, like Gymnasium's registry of environments.

Each system module under ``ttdp/systems/`` registers its :class:`~ttdp.systems.task.Task` when
imported; :func:`get_task` and :func:`task_names` import every system module first, so a new
system is one new file or folder here, with no edit anywhere else.
"""

from __future__ import annotations

import importlib
import os
import pkgutil

from .task import Task

__all__ = ["register", "get_task", "task_names", "unregister"]

_TASKS: dict[str, Task] = {}
# Modules of this package that hold no system (the contract itself and shared helpers).
_NOT_SYSTEMS = frozenset({"task", "registry", "rollout", "angles"})
_discovered = False


def register(task: Task, *, replace: bool = False) -> Task:
    """Add ``task`` under ``task.name`` and return it (``TASK = register(Task(...))``).

    Raises:
        TypeError: not a Task. ValueError: the name is taken (unless ``replace``).
    """
    if not isinstance(task, Task):
        raise TypeError(f"argument 'task': expected a Task, got {type(task).__name__}")
    old = _TASKS.get(task.name)
    if old is not None and old is not task and not replace:
        raise ValueError(f"argument 'task': a task named {task.name!r} is already registered")
    _TASKS[task.name] = task
    return task


def unregister(name: str) -> None:
    """Remove a task (tests that register throw-away tasks clean up with it)."""
    _TASKS.pop(name, None)


def _discover() -> None:
    global _discovered
    if _discovered:
        return
    # import_module, not an import statement: the package imports its systems, which import
    # this module, so a static import of the package here would be a cycle.
    for info in pkgutil.iter_modules([os.path.dirname(__file__)]):
        if not info.name.startswith("_") and info.name not in _NOT_SYSTEMS:
            importlib.import_module(f"{__package__}.{info.name}")
    _discovered = True


def task_names() -> list[str]:
    """Names of all registered tasks, sorted."""
    _discover()
    return sorted(_TASKS)


def get_task(name: str) -> Task:
    """The task registered as ``name``.

    Raises:
        ValueError: no such task (the message lists the registered ones).
    """
    _discover()
    if name not in _TASKS:
        raise ValueError(f"argument 'task': expected one of {sorted(_TASKS)}, got {name!r}")
    return _TASKS[name]
