"""The core never imports a backend: autobag_bt/ loads without sim/, hardware/ or MuJoCo."""

import subprocess
import sys

CODE = """
import pkgutil, importlib, sys
import autobag_bt
for m in pkgutil.walk_packages(autobag_bt.__path__, 'autobag_bt.'):
    importlib.import_module(m.name)
from autobag_bt.tree.nodes import all_node_types
all_node_types()
bad = sorted(n for n in sys.modules if n.split('.')[0] in ('sim', 'hardware', 'mujoco', 'abb_robot_client'))
print(','.join(bad))
"""


def test_core_imports_no_backend():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
