"""``compiled``: the one way a kernel of the planner is compiled (numba), on the ground floor so that any layer may
compile its own (the trajectory's peak search, the profiles' closed forms, the exact knot states).

A kernel is for the commonest request at a handful of joints, where numpy's per-call cost, not the arithmetic,
takes the time; each does the same floating-point operations in the same order as the numpy code it stands for
(numba contracts no multiply-add into a fused one), so it gives the same numbers, bit for bit.

numba is imported on the first call of a kernel, not at ``import planner`` (some 0.3 s of a process's start that most
processes, e.g. the CLI's or a batch worker's, may never need): ``compiled`` gives a ``Kernel`` placeholder; its first
call makes the numba dispatchers of every kernel defined so far and puts them in place of the placeholders in the
planner's module namespaces, so that later calls, and kernels calling kernels, reach the dispatcher directly (the cost
of a call is numba's own). ``planner.warm_up`` makes that first call before any request.
"""

from __future__ import annotations

import sys
import threading

_KERNELS: list[Kernel] = []
"""Every kernel defined, in definition order."""
_LOCK = threading.Lock()


class Kernel:
    """A function to be compiled by numba on first use; calls and attributes go to its numba dispatcher."""

    def __init__(self, function):
        self.function = function
        self.dispatcher = None
        self.__doc__ = function.__doc__
        self.__name__ = function.__name__
        self.__qualname__ = function.__qualname__
        self.__module__ = function.__module__
        self.__wrapped__ = function

    def __call__(self, *args):
        return (self.dispatcher or _dispatch_all(self))(*args)

    def __getattr__(self, name):  # only for names not set here: the dispatcher's (py_func, signatures, _cache, ...)
        if name in {"function", "dispatcher"}:
            raise AttributeError(name)
        return getattr(self.dispatcher or _dispatch_all(self), name)

    def __repr__(self):
        return f"<compiled kernel {self.__qualname__}>"


def compiled(function):
    """numba.njit(error_model="numpy": floating-point errors give inf or NaN, as numpy's, never an exception), cached on
    disk where numba finds a writable place (beside the source, NUMBA_CACHE_DIR, the user's cache directory), made on
    the first call (module docstring). Where no writable place is (a read-only install run by a user without a home,
    e.g. the image under an arbitrary uid) it is compiled in each process instead: numba's own cache=True would fail
    there."""
    kernel = Kernel(function)
    with _LOCK:
        _KERNELS.append(kernel)
    return kernel


def _njit(function):
    from numba import njit

    try:
        return njit(cache=True, error_model="numpy")(function)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return njit(error_model="numpy")(function)


def _dispatch_all(called: Kernel):
    """Make the dispatcher of every kernel that has none yet, and put every dispatcher in place of its placeholder in the
    kernels' own globals and the planner's loaded modules (a kernel calling a kernel must see a dispatcher when numba
    compiles it). Returns ``called``'s dispatcher."""
    with _LOCK:
        if called.dispatcher is not None:
            return called.dispatcher
        for kernel in _KERNELS:
            if kernel.dispatcher is None:
                kernel.dispatcher = _njit(kernel.function)
        namespaces = [kernel.function.__globals__ for kernel in _KERNELS]
        namespaces += [vars(module) for name, module in list(sys.modules.items()) if name.partition(".")[0] == "planner" and module is not None]
        for namespace in {id(namespace): namespace for namespace in namespaces}.values():
            for name, value in list(namespace.items()):
                if isinstance(value, Kernel):
                    namespace[name] = value.dispatcher
        return called.dispatcher
