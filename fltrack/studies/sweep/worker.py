"""Dask worker preload of a sweep's LocalCluster (``preload=[this module]``): the worker
processes ignore SIGINT and SIGHUP, which a terminal's Ctrl-C and its closing send to the
whole process group -- the sweep's own process decides what an interrupt does (stop
submitting, keep the rows, close the cluster: :mod:`.engine`), as the isolation workers of
fltrack.master.worker do."""
import signal
import threading


def dask_setup(worker):
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGHUP):
            signal.signal(sig, signal.SIG_IGN)
