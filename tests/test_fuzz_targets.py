"""The coverage-guided fuzz targets (benchmarks/fuzz): committed inputs, the invariant checks, a short atheris pass.

Every file under tests/fuzz_corpus/<target>/ (the seeds, and the input of each crash the fuzzer
found, named regress-*) runs through its target here without atheris; the short pass runs each
target under atheris for a few thousand executions and skips, with the reason, where atheris is
not installed.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from benchmarks.fuzz import targets
from benchmarks.fuzz.seeds import CORPUS, seeds
from benchmarks.fuzz.targets import TARGETS, InvariantViolation
from fs_ecu.model.config import ConfigError, load_config

COMMITTED = sorted(p for p in CORPUS.glob("*/*") if p.is_file())


def test_every_target_has_committed_seeds() -> None:
    assert sorted({p.parent.name for p in COMMITTED}) == sorted(TARGETS)


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_committed_input_passes_its_target(path: Path) -> None:
    TARGETS[path.parent.name].run(path.read_bytes())


@pytest.mark.parametrize("name, accepted", [("fs_receive", 24), ("toyota_receive", 21)])
def test_the_frame_seeds_reach_the_accept_path(name: str, accepted: int) -> None:
    TARGETS[name].run(seeds()[name][0])
    iface = targets._interface(*{"fs_receive": ("fs_ecu", "paper"),
                                 "toyota_receive": ("toyota_rav4_tss2", "toyota_rav4_tss2")}[name]).root
    assert sum(iface.stats.accepted.values()) == accepted and iface.stats.rejected_total == 0


def test_the_receiver_state_is_fresh_for_each_input() -> None:
    seed = seeds()["fs_receive"][0]
    TARGETS["fs_receive"].run(seed)
    TARGETS["fs_receive"].run(seed)   # the same counters again: a receiver that kept its state would reject
    iface = targets._interface("fs_ecu", "paper").root
    assert iface.stats.rejected_total == 0 and sum(iface.stats.accepted.values()) == 24


def test_frame_records_round_trip() -> None:
    rec = targets.frame_record(1, b"\x01\x02", dt_choice=3) + targets.frame_record(0x18DAF110, b"", raw_id=True,
                                                                                  ext=True, remote=True, dt_choice=0)
    (m1, dt1), (m2, dt2) = targets.frames(rec, (0xC0, 0xD0))
    assert (m1.arbitration_id, bytes(m1.data), dt1, m1.is_extended_id) == (0xD0, b"\x01\x02", 0.02, False)
    assert (m2.arbitration_id, m2.is_extended_id, m2.is_remote_frame, dt2) == (0x18DAF110, True, True, 0.0)


def test_a_nan_or_out_of_range_car_state_is_a_violation() -> None:
    from fs_ecu.ecu.interface import CarState

    ranges = {"ego_speed": (0.0, 70.0), "lead_gap": (0.0, 300.0), "lead_rel_speed": (-50.0, 50.0)}
    good = CarState(10.0, True, 30.0, -1.0, True, True, True, True)
    targets._check_car_state(good, ranges, 0)
    for bad in (CarState(math.nan, True, 30.0, -1.0, True, True, True, True),
                CarState(10.0, True, 301.0, -1.0, True, True, True, True),
                CarState(10.0, False, 30.0, 0.0, True, True, True, True),      # a gap without a lead
                CarState(10.0, True, 30.0, -1.0, True, True, True, True, set_speed=math.inf)):
        with pytest.raises(InvariantViolation):
            targets._check_car_state(bad, ranges, 0)
    with pytest.raises(InvariantViolation):
        targets._check_car_state(good, ranges, 1)                            # frames_rejected went down


def test_a_config_file_that_is_not_utf8_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "config.yaml"
    path.write_bytes((CORPUS / "config_yaml" / "regress-not-utf8").read_bytes())
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_config(path)


def _atheris_missing() -> str | None:
    from benchmarks.fuzz.run import available
    return available()


@pytest.mark.slow   # ~20 s a target on a loaded 2-core machine, most of it instrumenting the imports
@pytest.mark.skipif(_atheris_missing() is not None, reason=str(_atheris_missing()))
@pytest.mark.parametrize("name", list(TARGETS))
def test_a_short_atheris_pass_finds_no_crash(name: str, tmp_path: Path) -> None:
    from benchmarks.fuzz.run import fuzz_target

    result = fuzz_target(name, tmp_path, runs=2000, timeout_s=300)
    assert not result.crashes and not result.error, result.tail
    assert result.executions >= 2000 and result.edges > 0, result.tail


# ------------------------------------------------------------ what the crashes the fuzzer found now do
def _copy(tmp_path: Path, target: str, name: str, suffix: str) -> Path:
    path = tmp_path / f"input{suffix}"
    path.write_bytes((CORPUS / target / name).read_bytes())
    return path


def test_a_candump_time_that_is_not_finite_is_a_format_error_naming_the_line(tmp_path: Path) -> None:
    from fs_ecu.logs.decode import FrameReader, LogFormatError

    with pytest.raises(LogFormatError, match="not finite") as exc:
        list(FrameReader(_copy(tmp_path, "candump_log", "regress-time-1e-huge", ".log")))
    assert str(exc.value).split(": ")[0].endswith("input.log:2")   # file and line


def test_a_libpanda_row_with_an_infinite_time_is_a_bad_row(tmp_path: Path) -> None:
    from fs_ecu.logs.decode.libpanda import LibpandaReader

    reader = LibpandaReader(_copy(tmp_path, "libpanda_csv", "regress-inf-time", ".csv"))
    assert sum(len(c) for c in reader) == 2 and reader.bad_rows == 1 and "line 3" in reader.bad_examples[0]


def test_a_table_member_that_is_not_an_npy_array_is_a_table_error(tmp_path: Path) -> None:
    from fs_ecu.model.table import SafetyTable, TableError

    data = (CORPUS / "table_npz" / "regress-meta-not-npy").read_bytes()
    path = tmp_path / "table.npz"
    path.write_bytes(targets.npz_from_parts(data[1:].split(targets.NPZ_SEP)))
    with pytest.raises(TableError, match="not .npy arrays"):
        SafetyTable.load(path)


def test_a_python_can_frame_with_an_impossible_length_is_a_format_error(tmp_path: Path) -> None:
    from fs_ecu.logs.decode import FrameReader, LogFormatError

    with pytest.raises(LogFormatError, match=r"impossible frame \(ID 0xC6, length 3355442"):
        list(FrameReader(_copy(tmp_path, "asc_log", "regress-remote-dlc-huge", ".asc")))


def test_table_meta_with_an_invalid_code_point_is_a_table_error(tmp_path: Path) -> None:
    from fs_ecu.model.table import SafetyTable, TableError

    data = (CORPUS / "table_npz" / "regress-meta-bad-codepoint").read_bytes()
    path = tmp_path / "table.npz"
    path.write_bytes(targets.npz_from_parts(data[1:].split(targets.NPZ_SEP)) if data[0] % 2 else data[1:])
    with pytest.raises(TableError):
        SafetyTable.load(path)
