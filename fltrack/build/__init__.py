"""Building the FMUs (host side: nothing here goes into an FMU).

* ``bundle``         the block's adapter and the fltrack modules it imports, checked to need
                     only the standard library; the deterministic zip
* ``description``    modelDescription.xml parts the FMI 2 and FMI 3 builds share
* ``fmi2``           the FMI 2.0 Co-Simulation FMUs on pythonfmu's binary (fmus/<block>.fmu)
* ``fmi3``           the FMI 3.0 Model Exchange + Co-Simulation FMUs on pythonfmu3's binary
                     (fmus/fmi3/<block>.fmu)
* ``c_plant``        the independent C plant (fmus/c_plant.fmu), compiled with gcc
* ``elf_patch``      the fix of pythonfmu's / pythonfmu3's exit-time use-after-free
* ``ref_results``    the FMI-LS-REF reference results inside each FMU and crosscheck/
* ``docs``           docs/interfaces.md from the interface tables
"""
