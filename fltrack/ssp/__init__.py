"""SSP 1.0: reading and writing system structures (``files``: .ssd, .ssv, packed .ssp) and
the generators of fltrack's systems (``quadrotor``: the paper's Section IV loop,
``formation``: N agents on a communication graph).  Nobody writes a system file by hand."""
import importlib

__all__ = ["ComponentDef", "Connection", "Connector", "Parameter", "SspError", "SystemDef",
           "component_parameters", "packed", "read_ssv", "read_system", "ssd_bytes",
           "ssv_bytes", "write_files", "write_ssp"]
#: the names light enough to load without lxml (SspError: a command line's error handling)
_LIGHT = {"SspError": "system_def"}


def __getattr__(name):
    """The public names, loaded when first used (``files`` loads lxml: a quick start)."""
    if name not in __all__:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_LIGHT.get(name, 'files')}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
