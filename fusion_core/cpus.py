"""The cores this process may use for its own threads (ONNX Runtime's, OpenCV's).

A process alone uses every core it may run on. A worker of a pool of N gets an equal share
(:func:`share_cpus`, at its start), so that N workers with their threads never ask for more
cores than there are: on 2 cores, 2 workers with 2 threads each run slower than one. BLAS is
the exception: fusion's matrices are tiny, and a frame is fused with BLAS on one thread
(:func:`one_blas_thread`).
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager
from functools import cache

import cv2
from threadpoolctl import ThreadpoolController

#: the variable that carries a process's share of the cores (OpenMP's, read by BLAS too)
THREADS_VARIABLE = "OMP_NUM_THREADS"


def available_cpus() -> int:
    """The cores this process may run on (its affinity where the system has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def thread_budget() -> int:
    """The threads this process may use: its share when a pool gave it one, else every core."""
    try:
        return max(1, int(os.environ[THREADS_VARIABLE]))
    except (KeyError, ValueError):
        return available_cpus()


def share_cpus(workers: int) -> int:
    """Give this process (one of ``workers`` alike) its share of the cores, at least one; the
    share."""
    share = max(1, available_cpus() // workers)
    os.environ[THREADS_VARIABLE] = str(share)
    cv2.setNumThreads(share)
    return share


def one_blas_thread() -> AbstractContextManager:
    """A context in which BLAS (numpy's and scipy's) runs on one thread: on matrices of a few
    thousand rows and 3 to 64 columns (a scan's RANSAC residuals, a cluster's covariance) the
    hand-off to other threads costs more than they save."""
    return _blas_libraries().limit(limits=1, user_api="blas")


@cache
def _blas_libraries() -> ThreadpoolController:
    """The thread pools of the libraries loaded at the first call (numpy's, scipy's)."""
    return ThreadpoolController()
