"""Shared helpers of the benchmark scripts: run the CLI, read angle CSVs, compare with ground truth."""
from __future__ import annotations

import csv
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HANDCAL = [sys.executable, "-m", "handcal.app.cli.main"]


def source_tree(root: Path) -> tuple[str, str]:
    """(PYTHONPATH entry, CLI module) that run the code of the source tree `root` (e.g. an earlier commit's export).

    Since the `handcal` namespace (issue 22) a tree's packages are `handcal.*`: a temporary folder holding a
    `handcal` link to the tree stands for the installed package. An older tree runs as top-level packages."""
    import tempfile

    root = Path(root).resolve()
    if not (root / "core").is_dir():
        return str(root), "calibration.cli"
    shim = Path(tempfile.mkdtemp(prefix="handcal_tree_"))
    (shim / "handcal").symlink_to(root, target_is_directory=True)
    return str(shim), "handcal.app.cli.main"


def run(*args, check=True, root=None) -> tuple[float, subprocess.CompletedProcess]:
    """`handcal ARGS` (from this tree, or from the source tree `root`, e.g. an export of an earlier commit)."""
    import os

    t0 = time.perf_counter()
    cmd, env = HANDCAL, None
    if root is not None:
        path, module = source_tree(root)
        cmd, env = [sys.executable, "-m", module], {**os.environ, "PYTHONPATH": path}
    proc = subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, cwd=root or ROOT, env=env)
    dt = time.perf_counter() - t0
    if check and proc.returncode != 0:
        raise RuntimeError(f"handcal {' '.join(map(str, args))} failed ({proc.returncode}): {proc.stderr.strip()}")
    return dt, proc


def read_angle_csv(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return data[:, 0], {name: data[:, i] for i, name in enumerate(header) if i > 0}


def errors(est_t, est: dict, truth_t, truth: dict) -> dict[str, np.ndarray]:
    """Per column: estimate − truth (truth linearly interpolated at the estimate's times)."""
    out = {}
    for name, values in est.items():
        if name not in truth:
            continue
        ref = np.interp(est_t, truth_t, truth[name], left=np.nan, right=np.nan)
        d = values - ref
        out[name] = d[np.isfinite(d)]
    return out


def stats(d: np.ndarray) -> tuple[float, float, float, int]:
    if d.size == 0:
        return (np.nan, np.nan, np.nan, 0)
    return float(d.mean()), float(d.std()), float(np.sqrt(np.mean(d ** 2))), int(d.size)


def import_cost(module: str, preloaded: str, repeats: int) -> tuple[float, float]:
    """(median, min) seconds `import MODULE` adds in a fresh interpreter that has already imported `preloaded`
    (e.g. "numpy, handcal.calibration.glove.models"): the price a run pays the first time it needs the module."""
    probe = f"import time, {preloaded}\nt = time.perf_counter()\n{{stmt}}\nprint(time.perf_counter() - t)"
    out = []
    for _ in range(repeats):
        got = {}
        for stmt in ("pass", f"import {module}"):
            p = subprocess.run([sys.executable, "-c", probe.format(stmt=stmt)], capture_output=True, text=True,
                               check=True)
            got[stmt] = float(p.stdout)
        out.append(got[f"import {module}"] - got["pass"])
    return float(np.median(out)), float(np.min(out))


def probe_cost(probe: str, variants: dict, session, work, repeats: int) -> dict:
    """{variant: [best wall s, best CPU s]} of `python -c PROBE ARG SESSION OUT` in fresh processes, the variants
    interleaved (their order reversed every other round); `variants`: name -> ARG. The probe prints
    "wall cpu" as its last stderr line."""
    best = {k: [np.inf, np.inf] for k in variants}
    for r in range(repeats):
        for k in (list(variants) if r % 2 == 0 else list(variants)[::-1]):
            p = subprocess.run([sys.executable, "-c", probe, variants[k], str(session), str(Path(work) / f"out-{r}-{k[:5]}")],
                               capture_output=True, text=True, check=True)
            wall, cpu = map(float, p.stderr.strip().splitlines()[-1].split())
            best[k] = [min(best[k][0], wall), min(best[k][1], cpu)]
    return best


def map_jobs(fn, jobs: list, n_jobs: int) -> list:
    """[fn(job) for job in jobs], in `n_jobs` worker processes when more than one (fn: a module-level function)."""
    if n_jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(n_jobs) as ex:
            return list(ex.map(fn, jobs))
    return [fn(j) for j in jobs]


def map_levels(fn, levels, subjects, extra: tuple, n_jobs: int, prefix: str) -> dict:
    """{level: [fn((seed, hand, level, work, *extra)) for each subject "SEED:HAND_MM"]}, every job in one
    `map_jobs` over a temporary work folder named `prefix`, levels outer."""
    import tempfile

    pairs = [(int(a), float(b)) for a, b in (s.split(":") for s in subjects)]
    with tempfile.TemporaryDirectory(prefix=prefix) as work:
        jobs = [(seed, hand, lv, work, *extra) for lv in levels for seed, hand in pairs]
        results = map_jobs(fn, jobs, n_jobs)
    return {lv: [r for r, j in zip(results, jobs) if j[2] == lv] for lv in levels}


def print_glove_table(cols, names, rms, extra_groups=()) -> None:
    """Print a markdown table of the glove's RMS (deg): a row per angle column of `cols`, a column per name of
    `names`, the cell `rms(name, [column])`; then bold pooled rows for the glove fingers (every column not the
    thumb's), the glove thumb and each (title, columns) of `extra_groups`."""
    fingers = [c for c in cols if not c.startswith("thumb")]
    thumb = [c for c in cols if c.startswith("thumb")]
    print("| column | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for c in cols:
        print(f"| {c} | " + " | ".join(f"{rms(v, [c]):.2f}" for v in names) + " |")
    for g, cs in (("glove fingers", fingers), ("glove thumb", thumb), *extra_groups):
        print(f"| **{g}** | " + " | ".join(f"**{rms(v, cs):.2f}**" for v in names) + " |")


def squared_errors(errors: dict) -> dict:
    """{column: (sum of squared errors deg^2, count)} of {column: errors (n,) deg}: what `pooled_rms` pools."""
    return {c: (float(np.sum(d * d)), int(d.size)) for c, d in errors.items()}


def pooled_rms(rows, variant, cols) -> float:
    """deg: the RMS over `rows` (each {'sq': {variant: squared_errors(...)}}) of the columns `cols`; NaN: none."""
    s = sum(r["sq"][variant][c][0] for r in rows for c in cols if c in r["sq"][variant])
    n = sum(r["sq"][variant][c][1] for r in rows for c in cols if c in r["sq"][variant])
    return float(np.sqrt(s / n)) if n else float("nan")


def glove_parser(doc: str, default_subjects):
    """An argparse parser described by `doc`'s first line, with the glove benchmarks' --subjects, --levels, --jobs."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(default_subjects), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=["nominal", "noisy"])
    ap.add_argument("--jobs", type=int, default=2)
    return ap


def pool_errors(rows, keys) -> dict:
    """{key: {column: (samples,) deg}} each row's r["err"][key][column] error samples joined over the rows."""
    from collections import defaultdict

    pools = {k: defaultdict(list) for k in keys}
    for r in rows:
        for k in keys:
            for c, d in r["err"][k].items():
                pools[k][c].append(d)
    return {k: {c: np.concatenate(d) for c, d in p.items()} for k, p in pools.items()}


def print_timed_header(t0: float, load0: float, subjects) -> None:
    """Print the run's date, subjects, time since t0 (`time.perf_counter()`) and load average from load0 to now."""
    import os

    print(f"# {time.strftime('%Y-%m-%d %H:%M')} subjects {' '.join(subjects)}; "
          f"{time.perf_counter() - t0:.0f} s, load average {load0:.1f} -> {os.getloadavg()[0]:.1f}")


def print_run_header(subjects) -> float:
    """Print the run's date, load average and subjects (the first line of a glove benchmark's output); returns
    `time.perf_counter()` for the run's time."""
    import os

    print(f"# {time.strftime('%Y-%m-%d %H:%M')} load average {os.getloadavg()[0]:.1f}; subjects {' '.join(subjects)}")
    return time.perf_counter()


def print_per_subject(rows, variants, fingers) -> None:
    """Each subject's glove fingers per variant, and each variant's mean `process_session` CPU time (rows as
    `pooled_rms` reads them, each with 'label' and 'cpu_s': {variant: s})."""
    print("\nper subject, glove fingers: " + ", ".join(
        f"{r['label']} " + " / ".join(f"{pooled_rms([r], v, fingers):.2f}" for v in variants) for r in rows))
    print("process_session CPU s, mean: " + " / ".join(
        f"{np.mean([r['cpu_s'][v] for r in rows]):.1f}" for v in variants))


def print_run_footer(t0: float) -> None:
    """The run's time since `t0` (`print_run_header`'s) and the load average at its end."""
    import os

    print(f"\n# {time.perf_counter() - t0:.0f} s; load average {os.getloadavg()[0]:.1f}")
