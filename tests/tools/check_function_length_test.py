#!/usr/bin/env python3
"""scripts/check-function-length names a function over the limit and passes shorter ones."""
import pathlib
import subprocess
import sys
import tempfile

script = pathlib.Path(sys.argv[1])
with tempfile.TemporaryDirectory() as tmp:
    root = pathlib.Path(tmp)
    (root / "synth").mkdir()
    short = "int Short(int x) {\n" + "  x += 1;\n" * 10 + "  return x;\n}\n"
    one_line = "bool IsSpace(char c) { return c == ' '; }\n"
    (root / "synth" / "a.cc").write_text(one_line + "\n" + short)
    ok = subprocess.run([sys.executable, script, root], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    long = ("Result<int> Long(const std::vector<int>& v,\n                 int y) {\n" +
            "  y += 1;\n" * 85 + "  return y;\n}\n")
    (root / "synth" / "b.cc").write_text(short + "\n" + long)
    bad = subprocess.run([sys.executable, script, root], capture_output=True, text=True)
    assert bad.returncode == 1, bad.stdout
    assert "synth/b.cc:15: 89 lines: Result<int> Long(" in bad.stdout, bad.stdout
print("check-function-length: a function over the limit is named, shorter ones pass")
