"""CLI start-up stays cheap: building the parser imports no command's numerics, plotting or JAX."""

import subprocess
import sys

PROBE = """
import sys
before = set(sys.modules)
from phjax.cli import build_parser
build_parser().format_help()
new = sorted(m for m in set(sys.modules) - before if m.split(".")[0] in ("phjax", "jax", "numpy", "matplotlib"))
print(" ".join(new))
"""


def test_help_runs():
    out = subprocess.run([sys.executable, "-m", "phjax", "--help"], capture_output=True, text=True, check=True)
    assert "--no-cache" in out.stdout
    for name in ("curve", "plan", "sweep", "replan", "fleet"):
        assert name in out.stdout


def test_building_the_parser_imports_only_the_command_modules():
    code = "import phjax\n" + PROBE  # what the package itself costs is measured by the next test
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    new = out.stdout.split()
    commands = {f"phjax.commands.{n}" for n in ("curve", "plan", "sweep", "replan", "fleet", "montecarlo")}
    # phjax.commands._obstacles: the [obstacles] table's schema, shared by plan and sweep (no numerics)
    allowed = {"phjax.cli", "phjax.commands", "phjax.commands._obstacles", "phjax.config"} | commands
    assert set(new) <= allowed, sorted(set(new) - allowed)


def test_help_does_not_import_jax():
    code = "import sys\nfrom phjax.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n" \
           "print('jax' in sys.modules)"  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[-1] == "False"
