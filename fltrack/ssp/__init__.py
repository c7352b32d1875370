"""SSP 1.0: reading and writing system structures (``files``: .ssd, .ssv, packed .ssp) and
the generators of fltrack's systems (``quadrotor``: the paper's Section IV loop,
``formation``: N agents on a communication graph).  Nobody writes a system file by hand."""
from .files import (ComponentDef, Connection, Connector, Parameter, SspError, SystemDef,
                    component_parameters, packed, read_ssv, read_system, ssd_bytes, ssv_bytes,
                    write_files, write_ssp)

__all__ = ["ComponentDef", "Connection", "Connector", "Parameter", "SspError", "SystemDef",
           "component_parameters", "packed", "read_ssv", "read_system", "ssd_bytes",
           "ssv_bytes", "write_files", "write_ssp"]
