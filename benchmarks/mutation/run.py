"""`python -m benchmarks.mutation`: mutation testing of the safety code with mutmut, per module.

    python -m benchmarks.mutation                         # every module in benchmarks/mutation/modules.py
    python -m benchmarks.mutation --modules crc codec     # some modules
    python -m benchmarks.mutation --changed origin/main   # CI: only mutants on lines changed since that commit
    python -m benchmarks.mutation --write-docs            # also update the block in docs/reliability.md
    python -m benchmarks.mutation --modules guard --write-docs   # replace only that module's row there

Each module is mutated by mutmut against its own test files (modules.py), in its own mutants
folder under --out (default ./bench_out/mutation; mutmut keeps results there, so a rerun only
tests what changed; --fresh starts over). A mutant counts as killed when a test fails, times out
or crashes on it. A survivor is either killed by a new test or listed, with its reason, in
benchmarks/mutation_equivalent.yaml (matched by the mutant's id: its function and changed lines).

Exit status 1 if a module is below its target or a survivor on a changed line is not accounted for.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .modules import MODULES, Module, by_name

ROOT = Path(__file__).resolve().parents[2]
EQUIVALENT = ROOT / "benchmarks" / "mutation_equivalent.yaml"
DOCS = ROOT / "docs" / "reliability.md"
BEGIN, END = "<!-- mutation:begin (python -m benchmarks.mutation --write-docs) -->", "<!-- mutation:end -->"
DETECTED = {"killed", "timeout", "segfault"}   # a test failed, hung or crashed: the mutant was noticed
ALSO_COPY = ["dbc", "offline_reach", "hil"]     # what the tests read besides fs_ecu and tests/
CLASS_SEP = "ǁ"                                 # mutmut's separator in a method's mangled name


@dataclass
class ModuleResult:
    module: Module
    mutants: list[dict] = field(default_factory=list)   # name, status, diff, id, line, equivalent
    note: str = ""

    @property
    def counted(self) -> list[dict]:
        return [m for m in self.mutants if not m.get("equivalent")]

    @property
    def killed(self) -> int:
        return sum(m["status"] in DETECTED for m in self.counted)

    @property
    def survivors(self) -> list[dict]:
        return [m for m in self.counted if m["status"] not in DETECTED]

    @property
    def rate(self) -> float | None:
        return self.killed / len(self.counted) if self.counted else None


def mutant_id(name: str, diff: str) -> str:
    """Stable across renumbering: the mutated function and the lines the mutant changes."""
    function = name.rsplit("__mutmut_", 1)[0].rsplit(".", 1)[-1]
    changed = [ln[0] + ln[1:].strip() for ln in diff.splitlines()
               if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]
    return hashlib.sha1("\n".join([function, *changed]).encode()).hexdigest()[:12]


def load_equivalent(path: Path = EQUIVALENT) -> dict[str, dict]:
    """id -> entry; every entry must name its module and say why the mutant is equivalent."""
    if not path.exists():
        return {}
    entries = yaml.safe_load(path.read_text(encoding="utf-8")) or []
    out = {}
    for e in entries:
        if not (isinstance(e, dict) and e.get("id") and e.get("module") and str(e.get("reason", "")).strip()):
            raise ValueError(f"{path.name}: each entry needs id, module and reason: {e!r}")
        out[str(e["id"])] = e
    return out


def module_files(module: Module) -> list[Path]:
    return sorted(p.relative_to(ROOT) for pattern in module.paths for p in ROOT.glob(pattern)
                  if p.name != "__init__.py" or p.stat().st_size > 200)


def changed_lines(base: str, files: Sequence[Path], root: Path = ROOT) -> dict[str, set[int]]:
    """Lines of `files` that differ from `base` (added or modified, in the working tree's numbering)."""
    out: dict[str, set[int]] = {}
    diff = subprocess.run(["git", "diff", "-U0", base, "--", *map(str, files)], cwd=root, capture_output=True,
                          text=True, check=True).stdout
    current = None
    for line in diff.splitlines():
        if line.startswith("+++ "):
            current = line[6:] if line.startswith("+++ b/") else None
        elif line.startswith("@@") and current:
            m = re.match(r"@@ -\S+ \+(\d+)(?:,(\d+))? @@", line)
            start, count = int(m.group(1)), int(m.group(2) or 1)
            out.setdefault(current, set()).update(range(start, start + count))
    return out


def function_patterns(path: Path, lines: set[int]) -> list[str]:
    """mutmut name patterns of the functions and methods of `path` that contain one of `lines`."""
    module = ".".join(path.with_suffix("").parts)
    tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
    out = []

    def visit(body: list[ast.stmt], cls: str | None) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef) and cls is None:
                visit(node.body, node.name)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                    lines & set(range(node.lineno, (node.end_lineno or node.lineno) + 1)):
                mangled = f"x{CLASS_SEP}{cls}{CLASS_SEP}{node.name}" if cls else f"x_{node.name}"
                out.append(f"{module}.{mangled}__mutmut_*")
    visit(tree.body, None)
    return out


def run_module(module: Module, work: Path, patterns: list[str] | None, max_children: int,
               fresh: bool) -> list[dict]:
    """Run mutmut on one module in its own mutants folder; every mutant with its status and diff."""
    mutants_dir = work / module.name
    if fresh and mutants_dir.exists():
        shutil.rmtree(mutants_dir)
    settings = {
        "source_paths": ["fs_ecu"],
        "only_mutate": list(module.paths),
        "pytest_add_cli_args_test_selection": [t for t in module.tests if (ROOT / t).exists()],
        "mutants_dir": os.path.relpath(mutants_dir, ROOT),
        "also_copy": ALSO_COPY,
        "use_git_change_detection": False,
        # a mutant whose tests take 6x their usual CPU time is stuck (an endless loop): a timeout, detected
        "timeout_multiplier": 3.0,
    }
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the mutated copy must be what imports
    cmd = [sys.executable, "-m", "benchmarks.mutation.driver", json.dumps(settings)]
    log = work / f"{module.name}.log"
    with open(log, "w", encoding="utf-8") as fh:
        rc = subprocess.run([*cmd, "run", "--max-children", str(max_children), *(patterns or [])], cwd=ROOT,
                            env=env, stdout=fh, stderr=subprocess.STDOUT, check=False).returncode
    if rc != 0:
        raise RuntimeError(f"mutmut failed on {module.name} (exit {rc}); see {log}")
    rows_file = work / f"{module.name}.json"
    subprocess.run([*cmd, "collect", str(rows_file)], cwd=ROOT, env=env, check=True)
    return json.loads(rows_file.read_text(encoding="utf-8"))




def evaluate(module: Module, rows: list[dict], equivalent: dict[str, dict], work: Path,
             only_lines: dict[str, set[int]] | None) -> ModuleResult:
    result = ModuleResult(module)
    spans: dict[str, list[int]] = {}
    for meta in (work / module.name).rglob("*.py.meta"):
        path = meta.relative_to(work / module.name).with_suffix("").as_posix()
        for key, span in json.loads(meta.read_text(encoding="utf-8")).get("source_span_by_key", {}).items():
            spans[key] = [path, span[0], span[2]]
    for row in rows:
        path, first, last = spans.get(row["name"], [None, 0, 0])
        if only_lines is not None and not (only_lines.get(path, set()) & set(range(first, last + 1))):
            continue
        row["line"] = f"{path}:{first}" if path else "?"
        if "diff" in row:
            row["id"] = mutant_id(row["name"], row["diff"])
            eq = equivalent.get(row["id"])
            if eq:
                row["equivalent"] = eq["reason"].strip()
        result.mutants.append(row)
    return result


#: one row of the kill-rate table: module, mutants, killed, equivalent, survived, target
Row = tuple[str, int, int, int, int, float]


def _row(r: ModuleResult) -> Row:
    return (r.module.name, len(r.mutants), r.killed, len(r.mutants) - len(r.counted), len(r.survivors),
            r.module.target)


def _render(rows: Sequence[Row]) -> str:
    """The table of `rows` and their sum ("all"); a kill rate counts the mutants not equivalent."""
    def rate(n: int, k: int, e: int) -> str:
        return f"{100 * k / (n - e):.1f} %" if n > e else "-"

    head = ("module", "mutants", "killed", "equivalent", "survived", "kill rate", "target")
    body = [(name, str(n), str(k), str(e), str(sv), rate(n, k, e), f"{100 * target:.0f} %")
            for name, n, k, e, sv, target in rows]
    n_all, k_all, e_all, s_all = (sum(int(row[q]) for row in rows) for q in (1, 2, 3, 4))
    body.append(("all", str(n_all), str(k_all), str(e_all), str(s_all), rate(n_all, k_all, e_all), "90 %"))
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(b, widths)))
              for b in body]
    return "\n".join(lines)


def format_table(results: Sequence[ModuleResult]) -> str:
    return _render([_row(r) for r in results])


def format_survivors(results: Sequence[ModuleResult]) -> str:
    out = []
    for r in results:
        for m in r.survivors:
            changed = [ln for ln in m.get("diff", "").splitlines() if ln[:1] in "+-" and ln[:3] not in ("+++", "---")]
            out.append(f"- {r.module.name} {m['line']} [{m['status']}] id {m.get('id', '?')}: "
                       + " / ".join(ln.strip() for ln in changed)[:200])
    return "\n".join(out) if out else "(none)"


def merged_table(results: Sequence[ModuleResult], old_block: str) -> str:
    """The docs' table with the rows of `results` replaced and every other module's row kept from
    `old_block` (its last run), the "all" row summed again over the rows: a run of some modules
    updates theirs without a full run of the rest."""
    fresh = {r.module.name for r in results}
    known = {m.name for m in MODULES}
    rows: list[Row] = [_row(r) for r in results]
    for line in old_block.splitlines():
        cells = line.split()
        if cells and cells[0] in known and cells[0] not in fresh:
            rows.append((cells[0], int(cells[1]), int(cells[2]), int(cells[3]), int(cells[4]),
                         float(cells[-2]) / 100.0))
    order = {m.name: i for i, m in enumerate(MODULES)}
    return _render(sorted(rows, key=lambda row: order[row[0]]))


def docs_block() -> str:
    """The table now between the markers of docs/reliability.md ('' if none)."""
    text = DOCS.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        return ""
    return text[text.index(BEGIN) + len(BEGIN):text.index(END)]


def write_docs(table: str) -> None:
    text = DOCS.read_text(encoding="utf-8")
    block = f"{BEGIN}\n```text\n{table}\n```\n{END}"
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    DOCS.write_text(text, encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.mutation", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--modules", nargs="+", metavar="NAME", help="only these (names in benchmarks/mutation/modules.py)")
    p.add_argument("--changed", nargs="?", const="HEAD~1", metavar="BASE",
                   help="only mutants on lines changed since BASE (default HEAD~1), in the modules those lines are in")
    p.add_argument("--out", default="bench_out/mutation", metavar="DIR", help="output folder (default ./bench_out/mutation)")
    p.add_argument("--max-children", type=int, default=2, help="mutants tested in parallel (default 2)")
    p.add_argument("--fresh", action="store_true", help="forget mutmut's stored results and test every mutant again")
    p.add_argument("--write-docs", action="store_true", help="update the kill-rate table in docs/reliability.md")
    a = p.parse_args(argv)
    try:
        modules = by_name(a.modules) if a.modules else list(MODULES)
        equivalent = load_equivalent()
    except (KeyError, ValueError, yaml.YAMLError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(a.out).resolve()
    work = out / "work"
    work.mkdir(parents=True, exist_ok=True)
    results: list[ModuleResult] = []
    for module in modules:
        files = module_files(module)
        if not files:
            print(f"[mutation] {module.name}: no file matches {', '.join(module.paths)}; skipped", file=sys.stderr)
            continue
        only_lines = None
        patterns = None
        if a.changed:
            try:
                only_lines = changed_lines(a.changed, files)
            except subprocess.CalledProcessError as e:
                print(f"error: git diff {a.changed} failed: {e.stderr.strip()}", file=sys.stderr)
                return 2
            patterns = [pat for f, lines in only_lines.items() for pat in function_patterns(Path(f), lines)]
            if not patterns:
                continue
        print(f"[mutation] {module.name}: {', '.join(map(str, files))} against {', '.join(module.tests)}",
              file=sys.stderr, flush=True)
        rows = run_module(module, work, patterns, a.max_children, a.fresh)
        results.append(evaluate(module, rows, equivalent, work, only_lines))
    table = format_table(results) if results else "(no module to mutate)"
    survivors = format_survivors(results)
    text = f"{table}\n\nSurvivors (kill with a test, or record in {EQUIVALENT.name} with the reason)\n{survivors}\n"
    print(text)
    (out / "mutation_latest.txt").write_text(text, encoding="utf-8")
    (out / "mutation.json").write_text(json.dumps(
        [{"module": r.module.name, "rate": r.rate, "target": r.module.target, "mutants": r.mutants} for r in results],
        indent=1), encoding="utf-8")
    if a.write_docs and not a.changed:
        # a run of some modules replaces their rows; the others keep their last full run's
        write_docs(table if len(results) == len(MODULES) else merged_table(results, docs_block()))
    print(f"wrote {out / 'mutation_latest.txt'}, {out / 'mutation.json'}")
    if a.changed:
        return 1 if any(r.survivors for r in results) else 0
    low = [r for r in results if r.rate is not None and r.rate < r.module.target]
    return 1 if low else 0


if __name__ == "__main__":
    sys.exit(main())
