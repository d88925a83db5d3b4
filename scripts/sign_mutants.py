"""Which single sign flip in the physics does no test notice? (a mutation sweep)

    python scripts/sign_mutants.py [--modules car caravan ...] [--jobs 2] [--out sign_mutants.json]
                                   [--tests tests/test_a.py ...] [--sites car:17 ...]

The project's standard is that flipping any one sign in the physics fails some test. This
script checks it: for every `a + b`, `a - b` (turned into the other) and `-a` (the minus
dropped) in a physics module, it writes a copy of the project's code with that one change,
runs the physics tests against the copy (pytest, stopping at the first failure) and records
whether any failed. A mutant no test kills is listed with its line: either a test is missing,
or the flip cannot change a result (`x - 0.0`, a term of a branch no state reaches), which
the list lets a reader judge. Not part of the suite: a sweep over one module takes minutes.
"""
from __future__ import annotations

import argparse
import ast
import concurrent.futures
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PHYSICS = ROOT / "vehicle_physics"
MODULES = {"car": "car.py", "caravan": "caravan.py", "towball": "towball.py", "driver": "driver.py",
           "planar_body": "planar_body.py", "towed_caravan": "towed_caravan.py",
           "equilibrium": "equilibrium.py", "magic_formula": "tyre/magic_formula.py",
           "transient": "tyre/transient.py",
           # the classic car-trailer reference the eigenvalues are checked against (tests/test_stability_eigen.py)
           "classic": "../analysis/classic.py"}
PACKAGES = ("vehicle_physics", "tests", "master", "fmus", "analysis", "caravan_cosim", "ssp")
# the golden derivatives first: they kill most mutants in a second
TESTS = ["tests/test_golden_derivatives.py", "tests/test_towball_link.py", "tests/test_hitch_kinematics.py",
         "tests/test_vehicle_outputs_energy.py", "tests/test_car_wind_and_checks.py",
         "tests/test_tyre_coefficients.py", "tests/test_car_statics.py", "tests/test_car_dynamics.py",
         "tests/test_caravan_physics.py", "tests/test_caravan_formulations.py", "tests/test_planar_body.py",
         "tests/test_tyre_magic_formula.py", "tests/test_tyre_transient.py", "tests/test_tyre_stated_properties.py",
         "tests/test_driver_models.py", "tests/test_driver_steerpad.py", "tests/test_integrators.py",
         "tests/test_stability_eigen.py"]


class _Flip(ast.NodeTransformer):
    """Flip the k-th sign site (in ast.walk order) of a module."""

    def __init__(self, k: int):
        self.k, self.seen, self.where = k, -1, None

    def _hit(self, node) -> bool:
        self.seen += 1
        if self.seen == self.k:
            self.where = (node.lineno, node.col_offset)
            return True
        return False

    def visit_BinOp(self, node):
        self.generic_visit(node)
        if isinstance(node.op, (ast.Add, ast.Sub)) and self._hit(node):
            node.op = ast.Sub() if isinstance(node.op, ast.Add) else ast.Add()
        return node

    def visit_UnaryOp(self, node):
        self.generic_visit(node)
        if isinstance(node.op, ast.USub) and self._hit(node):
            return node.operand
        return node


def sign_sites(source: str) -> int:
    tree = ast.parse(source)
    return sum(1 for n in ast.walk(tree) if (isinstance(n, ast.BinOp) and isinstance(n.op, (ast.Add, ast.Sub)))
               or (isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub)))


def mutant(source: str, k: int) -> tuple[str, tuple[int, int], str]:
    """(mutated source, (line, column), the original line) of site k."""
    flip = _Flip(k)
    tree = flip.visit(ast.parse(source))
    ast.fix_missing_locations(tree)
    line = source.splitlines()[flip.where[0] - 1].strip()
    return ast.unparse(tree), flip.where, line


def run_tests_on_copy(tests: list[str], changed: tuple[str, str] | None = None) -> subprocess.CompletedProcess:
    """pytest -x over `tests` in a copy of the project, with `changed` = (file relative to vehicle_physics,
    new text) written into it."""
    with tempfile.TemporaryDirectory(prefix="mutant_") as tmp:
        # a copy of the project's code, the tests among it: their conftest puts its own root first on
        # sys.path, ahead of the checkout that the editable install would find
        for package in PACKAGES:
            shutil.copytree(ROOT / package, Path(tmp) / package, ignore=shutil.ignore_patterns("__pycache__"))
        if changed is not None:
            (Path(tmp) / "vehicle_physics" / changed[0]).write_text(changed[1])
        env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
        return subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                              cwd=tmp, env=env, capture_output=True, text=True, timeout=1800)


def run_mutant(module: str, k: int, tests: list[str]) -> dict:
    relative = MODULES[module]
    text, (line, col), original = mutant((PHYSICS / relative).read_text(), k)
    proc = run_tests_on_copy(tests, (relative, text))
    killed_by = next((ln.split()[1] for ln in proc.stdout.splitlines() if ln.startswith(("FAILED ", "ERROR "))), None)
    if proc.returncode not in (0, 1):
        killed_by = killed_by or f"pytest exit {proc.returncode} (does not import or collect)"
    return {"module": module, "site": k, "line": line, "column": col, "code": original,
            "killed": proc.returncode != 0, "by": killed_by}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modules", nargs="+", default=list(MODULES), choices=list(MODULES))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--tests", nargs="+", default=TESTS)
    ap.add_argument("--out", default="sign_mutants.json")
    ap.add_argument("--sites", nargs="+", help="only these module:site pairs (an earlier sweep's numbering)")
    args = ap.parse_args(argv)
    jobs = [(m, k) for m in args.modules for k in range(sign_sites((PHYSICS / MODULES[m]).read_text()))]
    if args.sites:       # module:site pairs of an earlier sweep's list, run again
        jobs = [(m, int(k)) for m, _, k in (item.partition(":") for item in args.sites)]
    # the copy itself must pass, or every mutant would read as killed
    proc = run_tests_on_copy(args.tests)
    if proc.returncode != 0:
        print(f"the unchanged copy fails the tests, so no mutant can be judged:\n{proc.stdout[-3000:]}")
        return 1
    print(f"{len(jobs)} sign flips in {', '.join(args.modules)}", flush=True)
    results = []
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        for n, r in enumerate(pool.map(lambda job: run_mutant(*job, args.tests), jobs), 1):
            results.append(r)
            if not r["killed"]:
                print(f"survived: {r['module']} line {r['line']}: {r['code']}", flush=True)
            if n % 25 == 0:
                print(f"{n}/{len(jobs)} done", flush=True)
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    survivors = [r for r in results if not r["killed"]]
    print(f"{len(results) - len(survivors)} of {len(results)} killed; {len(survivors)} survived ({args.out})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
