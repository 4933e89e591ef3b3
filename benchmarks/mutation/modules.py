"""The modules under mutation, each with the test files that cover it.

One list, so a module that moves is one line to change. ``tests`` are the files mutmut runs
for that module: the ones that exercise it directly (a whole-suite run per mutant would be
hours); ``tests/test_mutation_*.py`` hold the tests written to kill survivors.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MODULES", "Module", "by_name"]


@dataclass(frozen=True)
class Module:
    name: str
    paths: tuple[str, ...]        # source files (globs), relative to the project root
    tests: tuple[str, ...]        # test files mutmut runs against this module's mutants
    target: float                 # kill rate the module must reach


SAFETY = 0.95
OTHER = 0.90

MODULES: tuple[Module, ...] = (
    Module("crc", ("fs_ecu/can/crc.py",), ("tests/test_ecu_codec.py", "tests/test_mutation_can.py"), SAFETY),
    Module("codec", ("fs_ecu/can/codec.py", "fs_ecu/can/unpacker.py"),
           ("tests/test_ecu_codec.py", "tests/test_ecu_malformed.py", "tests/test_ecu_unpacker.py",
            "tests/test_mutation_can.py"), SAFETY),
    Module("rx_state", ("fs_ecu/can/rx_state.py",), ("tests/test_ecu_counter.py", "tests/test_mutation_can.py"),
           SAFETY),
    Module("toyota_checksum", ("fs_ecu/vehicles/toyota_rav4_tss2/checksum.py",),
           ("tests/test_toyota_layout.py", "tests/test_mutation_toyota.py"), OTHER),
    Module("toyota_tx", ("fs_ecu/vehicles/toyota_rav4_tss2/txchannel.py",), ("tests/test_toyota_layout.py", "tests/test_mutation_toyota.py"),
           OTHER),
    Module("limiter", ("fs_ecu/ecu/limiter.py", "fs_ecu/model/limiter.py"), ("tests/test_ecu_core.py", "tests/test_mutation_limiter.py"),
           SAFETY),
    # not tests/test_guard_certified.py: its fixture certifies a table (~30 s per mutant); the survivor
    # tests drive the certified paths with the shipped table's stored certificate
    Module("guard", ("fs_ecu/ecu/guard.py",),
           ("tests/test_ecu_guard.py", "tests/test_ecu_guard_4d.py", "tests/test_mutation_guard.py",
            "tests/test_compiled_guard.py"), SAFETY),
    # the 4-D read, in its own module: mutmut's trampolines cannot be compiled by numba, so its tests are
    # the plain guard's (test_compiled_guard compiles this very file)
    Module("uniform_lookup", ("fs_ecu/model/uniform_lookup.py",),
           ("tests/test_ecu_guard.py", "tests/test_ecu_guard_4d.py", "tests/test_mutation_guard.py"), SAFETY),
    # not tests/test_guard_certified.py: its fixture certifies a table (~30 s per mutant); the survivor
    # tests drive the certified paths with the shipped table's stored certificate
    Module("controls", ("fs_ecu/ecu/controls.py",),
           ("tests/test_ecu_core.py", "tests/test_ecu_interface.py", "tests/test_mutation_controls.py"), SAFETY),
    Module("interface", ("fs_ecu/ecu/interface.py",), ("tests/test_ecu_interface.py", "tests/test_mutation_interface.py"),
           OTHER),
    # the vehicle interfaces, one entry per vehicle (the RAV4's checksum and transmit channel have theirs above)
    Module("fs_ecu_vehicle", ("fs_ecu/vehicles/fs_ecu/*.py",),
           ("tests/test_ecu_interface.py", "tests/test_ecu_core.py", "tests/test_mutation_vehicles.py"), OTHER),
    # the RAV4's ACC_CONTROL rules apart from its receive side and frames: the one safety rule of the car
    # (tests/test_toyota_guard_states.py covers it too, at ~20 s a run: too slow per mutant)
    Module("toyota_accel", ("fs_ecu/vehicles/toyota_rav4_tss2/carcontroller.py",),
           ("tests/test_mutation_toyota.py", "tests/test_toyota_reactions.py"), OTHER),
    Module("toyota", tuple(f"fs_ecu/vehicles/toyota_rav4_tss2/{f}.py" for f in
                           ("carstate", "interface", "logprofiles", "maneuvers", "values")),
           ("tests/test_toyota_reactions.py", "tests/test_toyota_layout.py", "tests/test_mutation_toyota.py"), OTHER),
    Module("certificate", ("fs_ecu/model/certificate.py", "fs_ecu/model/certified_rule.py", "fs_ecu/model/fallback_bound.py"),
           ("tests/test_certificate_coverage.py", "tests/test_mutation_certificate.py"), SAFETY),
    # the certificate behind the actuator; not tests/test_certify_lagged.py: its fixture builds a 4-D table
    # (~10 s per mutant, more on a shared machine): the survivor tests call the plain-Python rules directly
    Module("certificate_lag", tuple(f"fs_ecu/model/lag_{f}.py" for f in ("fallback_bound", "certified_rule", "certificate")),
           ("tests/test_mutation_certificate_lag.py",), SAFETY),
    Module("controller", ("fs_ecu/model/controller.py",),
           ("tests/test_ecu_controller.py", "tests/test_ecu_core.py", "tests/test_mutation_controller.py"), OTHER),
    Module("vehicle", ("fs_ecu/model/vehicle.py",),
           ("tests/test_ecu_interface.py", "tests/test_ecu_controller.py", "tests/test_mutation_vehicle.py"), OTHER),
    # tests/test_actuator_model.py compiles the step functions with numba, which cannot compile mutmut's
    # trampolines: the HIL's actuator tests and the survivor tests cover the same rules
    Module("actuator", ("fs_ecu/model/actuator.py",), ("tests/test_hil_actuator.py", "tests/test_mutation_actuator.py"),
           OTHER),
    Module("table", ("fs_ecu/model/table.py",),
           ("tests/test_ecu_table.py", "tests/test_ecu_guard.py", "tests/test_ecu_guard_4d.py",
            "tests/test_mutation_table.py"), OTHER),
)


def by_name(names: list[str]) -> list[Module]:
    known = {m.name: m for m in MODULES}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise KeyError(f"unknown module(s) {', '.join(unknown)}; known: {', '.join(known)}")
    return [known[n] for n in names]
