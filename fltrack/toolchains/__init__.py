"""fltrack's FMUs in other tools (host side).

* ``compliance``     fmpy validate, fmutool -check, the audit, the masters' rules and the live
                     probe, every finding graded error or warning (``fltrack check``)
* ``libcosim_ecos``  the packed SSP run in OSP's libcosim and ecos
* ``c_host``         a plain C99 FMI 2 host (no Python in the host)
* ``container``      the whole loop as one container FMU (fmpy's container binary)
"""
