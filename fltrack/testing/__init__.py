"""Helpers for FMU-level tests: drive one FMU instance through fmpy, see every status and
every logged message.  The helpers live in modules by job (runners: FMU instances;
binaries: fixtures, valgrind, shared libraries, core-only FMUs; fmi3_instance: one FMI 3
instance with its log; scenarios: swapped and
compiled scenarios, the command line; reference: expected responses); their public names
are re-exported here, where the tests import them."""
from .binaries import (VALGRIND_MISSING, assert_needs_only_libc_and_libm, build_fixture,
                       core_only_fmu, exit_errors_under_valgrind, shared_library_imports)
from .fmi3_instance import Inst3, quiet
from .reference import (FORMATION_SAFETY, check_consensus_decay, companion, csv_gap,
                        linear_response, staircase)
from .runners import (STATUS, Fmu3Runner, FmuRunner, core_parameter_message,
                      directional_derivative_gap, model_exchange_evaluation,
                      model_exchange_instance, refused_initialization, serialized_state_replay)
from .scenarios import (assert_fmu_set, cli, compiled_scenario, loop_blocks, scenario_with_fmus,
                        swap_second, swapped_scenario)

__all__ = ["FORMATION_SAFETY", "STATUS", "VALGRIND_MISSING", "Fmu3Runner", "FmuRunner", "Inst3",
           "assert_fmu_set", "assert_needs_only_libc_and_libm", "build_fixture",
           "check_consensus_decay", "cli", "companion", "compiled_scenario", "csv_gap",
           "core_only_fmu", "core_parameter_message", "directional_derivative_gap",
           "exit_errors_under_valgrind", "linear_response", "loop_blocks",
           "model_exchange_evaluation", "model_exchange_instance", "quiet", "refused_initialization",
           "scenario_with_fmus", "serialized_state_replay", "shared_library_imports",
           "staircase", "swap_second", "swapped_scenario"]
