"""The architecture holds: layers look only down, the core never imports a backend, no import cycles.

The static contracts are import-linter's (``[tool.importlinter]`` in pyproject.toml), over
every import statement, function-level ones included; the runtime check imports every
core module in a fresh interpreter and looks at what got loaded.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CODE = """
import pkgutil, importlib, sys
import autobag_bt
for m in pkgutil.walk_packages(autobag_bt.__path__, 'autobag_bt.'):
    importlib.import_module(m.name)
from autobag_bt.tree.nodes import all_node_types
assert 'Dilate' in all_node_types() and 'ActionBudget' in all_node_types()
bad = sorted(n for n in sys.modules if n.split('.')[0] in ('sim', 'hardware', 'mujoco', 'abb_robot_client'))
print(','.join(bad))
"""


def test_core_imports_no_backend_at_run_time():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == ""


def test_import_contracts_are_kept():
    lint = Path(sys.executable).with_name("lint-imports")
    out = subprocess.run([str(lint), "--no-cache"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    for contract in (
        "core layers look only down",
        "the core never imports a backend",
        "no import cycles",
        "sim: the adapter",
    ):
        assert f"{contract}" in out.stdout and "BROKEN" not in out.stdout
