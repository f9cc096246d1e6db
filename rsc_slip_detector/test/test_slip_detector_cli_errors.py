"""`./rsc bench detector` / `eval detector` with a missing or corrupt model file: exit code
2 and one line on stderr naming the file, never a traceback."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_a_missing_or_corrupt_model_file_is_refused_in_one_line(tmp_path):
    missing = tmp_path / "missing.pt"
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_text("not a model\n")
    for cmd, model, fragment in ((["bench", "detector", "--hops", "3"], missing, "does not exist"),
                                 (["eval", "detector", "--trials", "1"], corrupt, "is corrupt or not a torch file")):
        proc = subprocess.run([str(ROOT / "rsc"), *cmd, "--model", str(model)], capture_output=True, text=True,
                              timeout=120, env={**os.environ, "RSC_TRACEBACK": ""})
        lines = proc.stderr.splitlines()
        assert proc.returncode == 2, proc.stderr
        assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert lines[0].startswith(f"rsc {' '.join(cmd[:2])}: model file {model}") and fragment in lines[0], lines
