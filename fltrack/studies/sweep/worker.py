"""Dask worker preload of a sweep's LocalCluster (``preload=[this module]``): the worker
processes ignore SIGINT, which a terminal's Ctrl-C sends to the whole process group -- the
sweep's own process decides what an interrupt does (stop submitting, keep the rows, close
the cluster: :mod:`.engine`), as the isolation workers of fltrack.master.worker do."""
import signal
import threading


def dask_setup(worker):
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
