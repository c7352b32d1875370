"""FMU log messages reach the logger of the instance that sent them, whatever else lives
in the process (fltrack.master.fmi_log.LogDispatch)."""
import gc

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fltrack.testing import FmuRunner


def test_each_instance_logs_to_its_own_logger(fmus):
    a = FmuRunner(fmus["plant"], "a")
    b = FmuRunner(fmus["plant"], "b")      # created last: fmpy's proxy would route all to b
    a.init(M=-1.0)                          # invalid mass: logged at error by instance a only
    assert any("parameter 'M'" in m for s, m in a.messages("error")), a.messages()
    assert b.logger.errors == 0 and b.messages("error") == []
    assert a.logger.errors >= 1
    a.free(), b.free()


def test_messages_after_a_logger_is_gone(fmus, capfd):
    """A logger collected, then an instance on fmpy's default callbacks logs: the message is
    printed (as fmpy prints it), not sent to freed memory (which segfaulted)."""
    r = FmuRunner(fmus["controller"], "gone")
    r.init()
    r.free()
    del r
    gc.collect()
    md = read_model_description(str(fmus["controller"]))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmus["controller"])),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="default")
    fmu.instantiate(loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    try:
        fmu.getDirectionalDerivative([0], [1], [1.0])   # not supported: logs an error
    except Exception:
        pass
    fmu.terminate()
    fmu.freeInstance()
    assert "fmi2GetDirectionalDerivative" in capfd.readouterr().out
