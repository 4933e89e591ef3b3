"""`python -m benchmarks.fuzz`: coverage-guided fuzzing of each target with atheris (libFuzzer).

    python -m benchmarks.fuzz                          # every target, 1,000,000 executions each
    python -m benchmarks.fuzz --runs 5000 fs_receive   # one target, a short pass
    python -m benchmarks.fuzz --seconds 60             # every target for a minute
    python -m benchmarks.fuzz --write-docs             # also update the table in docs/reliability.md

Each target runs in its own process (libFuzzer owns it), with the fs_ecu modules (and python-can's
readers) instrumented for edge coverage. The corpus starts from tests/fuzz_corpus/<target>/ (seeds
and the regression inputs of earlier crashes) plus excerpts of ../shared/data where present; what
the fuzzer adds goes to --out (default ./bench_out/fuzz/<target>/corpus), and a crashing input to
--out/<target>/crash-*: commit it under tests/fuzz_corpus/<target>/ as a regression input.

Exit status 1 if a target crashed (an unexpected exception or a broken invariant).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "reliability.md"
BEGIN, END = "<!-- fuzz:begin (python -m benchmarks.fuzz --write-docs) -->", "<!-- fuzz:end -->"
INSTRUMENT = ["fs_ecu", "can.io", "benchmarks.fuzz.targets"]


@dataclass
class FuzzResult:
    target: str
    executions: int = 0
    edges: int = 0            # libFuzzer's "cov:": instrumented edges reached
    features: int = 0         # "ft:"
    corpus: int = 0           # inputs the fuzzer kept
    seconds: float = 0.0
    crashes: list[str] = field(default_factory=list)   # paths of crashing inputs
    error: str = ""           # a message when the run itself failed
    tail: str = ""


def available() -> str | None:
    """None if atheris can run here, else why not."""
    try:
        import atheris  # noqa: F401
    except ImportError as exc:
        return f"atheris is not installed ({exc}); pip install -e '.[fuzz]'"
    return None


def worker(name: str, libfuzzer_args: list[str]) -> None:
    """In this process: instrument, warm up on the seeds, hand over to libFuzzer (it exits the process)."""
    import atheris

    with atheris.instrument_imports(include=INSTRUMENT):
        from benchmarks.fuzz import seeds as seeds_mod
        from benchmarks.fuzz.targets import TARGETS
        target = TARGETS[name]
        for data in seeds_mod.seeds()[name]:   # imports everything the target reaches, instrumented
            target.run(data)

    atheris.Setup([sys.argv[0], *libfuzzer_args], target.run)
    atheris.Fuzz()


def _prepare(name: str, out: Path) -> tuple[Path, list[Path]]:
    from benchmarks.fuzz.seeds import CORPUS, shared_seeds

    work = out / name
    corpus = work / "corpus"
    corpus.mkdir(parents=True, exist_ok=True)
    for i, data in enumerate(shared_seeds(name)):
        (corpus / f"shared-{i}").write_bytes(data)
    committed = CORPUS / name
    return work, [corpus] + ([committed] if committed.is_dir() else [])


def _parse(result: FuzzResult, text: str) -> None:
    for m in re.finditer(r"#(\d+)\s+\w+\s+cov: (\d+) ft: (\d+) corp: (\d+)", text):
        result.executions, result.edges, result.features, result.corpus = map(int, m.groups())
    done = re.search(r"stat::number_of_executed_units: (\d+)", text)
    if done:
        result.executions = int(done.group(1))


def fuzz_target(name: str, out: Path, runs: int | None = None, seconds: float | None = None,
                timeout_s: float | None = None) -> FuzzResult:
    """Fuzz one target in a child process; executions, edges and crashes from libFuzzer's output."""
    from benchmarks.fuzz.targets import TARGETS

    work, dirs = _prepare(name, out)
    for old in work.glob("crash-*"):
        old.unlink()
    args = [f"-max_len={TARGETS[name].max_len}", "-timeout=20", "-rss_limit_mb=2048", "-print_final_stats=1",
            f"-artifact_prefix={work}/"]
    if runs is not None:
        args.append(f"-runs={runs}")
    if seconds is not None:
        args.append(f"-max_total_time={max(1, int(seconds))}")
    cmd = [sys.executable, "-m", "benchmarks.fuzz.run", "--worker", name, "--", *args, *map(str, dirs)]
    result = FuzzResult(name)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s, check=False)
        text = proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as exc:
        text = (exc.stdout or b"").decode(errors="replace") + (exc.stderr or b"").decode(errors="replace")
        result.error = f"timed out after {timeout_s:g} s"
        proc = None
    result.seconds = time.perf_counter() - t0
    _parse(result, text)
    result.crashes = sorted(str(p) for p in work.glob("crash-*")) + sorted(str(p) for p in work.glob("timeout-*"))
    (work / "fuzz.log").write_text(text, encoding="utf-8")
    result.tail = text[-3000:]
    if proc is not None and proc.returncode != 0 and not result.crashes:
        result.error = f"exit {proc.returncode}"
    return result


def format_table(results: Sequence[FuzzResult]) -> str:
    head = ("target", "executions", "edges", "features", "corpus", "crashes", "seconds")
    body = [(r.target, f"{r.executions:,}", str(r.edges), str(r.features), str(r.corpus),
             str(len(r.crashes)) + (f" ({r.error})" if r.error else ""), f"{r.seconds:.0f}") for r in results]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(b, widths)))
              for b in body]
    return "\n".join(lines)


def write_docs(text: str) -> None:
    """Replace the block between the markers in docs/reliability.md (append it if they are missing)."""
    doc = DOCS.read_text(encoding="utf-8")
    block = f"{BEGIN}\n```text\n{text}\n```\n{END}"
    if BEGIN in doc and END in doc:
        doc = doc[:doc.index(BEGIN)] + block + doc[doc.index(END) + len(END):]
    else:
        doc = doc.rstrip("\n") + "\n\n" + block + "\n"
    DOCS.write_text(doc, encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--worker"]:
        rest = argv[3:] if argv[2:3] == ["--"] else argv[2:]
        worker(argv[1], rest)
        return 0
    from benchmarks.fuzz.targets import TARGETS

    p = argparse.ArgumentParser(prog="python -m benchmarks.fuzz", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("targets", nargs="*", metavar="TARGET", help=f"default: all ({', '.join(TARGETS)})")
    p.add_argument("--runs", type=int, default=None, help="executions per target (default 1,000,000)")
    p.add_argument("--seconds", type=float, default=None, help="or: seconds per target")
    p.add_argument("--out", default="bench_out/fuzz", metavar="DIR", help="output folder (default ./bench_out/fuzz)")
    p.add_argument("--write-docs", action="store_true", help="update the fuzz table in docs/reliability.md")
    a = p.parse_args(argv)
    unknown = [t for t in a.targets if t not in TARGETS]
    if unknown:
        print(f"error: unknown target(s) {', '.join(unknown)}; known: {', '.join(TARGETS)}", file=sys.stderr)
        return 2
    why = available()
    if why:
        print(f"error: {why}", file=sys.stderr)
        return 2
    runs = a.runs if a.runs is not None or a.seconds is not None else 1_000_000
    results = []
    for name in a.targets or list(TARGETS):
        print(f"[fuzz] {name}", file=sys.stderr, flush=True)
        results.append(fuzz_target(name, Path(a.out).resolve(), runs, a.seconds))
    table = format_table(results)
    print(table)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m benchmarks.fuzz " + (f"--runs {runs}" if runs is not None else f"--seconds {a.seconds:g}")
    (out / "fuzz_latest.txt").write_text(f"{command}\n{table}\n", encoding="utf-8")
    if a.write_docs:
        write_docs(f"{command}\n{table}")
    for r in results:
        for c in r.crashes:
            print(f"crash: {r.target}: {c}")
        if r.error:
            print(f"{r.target}: {r.error}\n{r.tail}")
    return 1 if any(r.crashes or r.error for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
