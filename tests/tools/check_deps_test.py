#!/usr/bin/env python3
"""scripts/check-deps refuses an include from a module above, and passes a tree without one."""
import pathlib
import subprocess
import sys
import tempfile

script = pathlib.Path(sys.argv[1])
modules = ["base", "devices", "align", "face", "sim", "ingest", "database", "store", "pipeline",
           "synth", "preview", "app"]
with tempfile.TemporaryDirectory() as tmp:
    root = pathlib.Path(tmp)
    for m in modules:
        (root / m).mkdir()
    (root / "store" / "store.h").write_text('#pragma once\n#include "database/pca.h"\n')
    (root / "database" / "pca.h").write_text('#pragma once\n#include "base/status.h"\n')
    ok = subprocess.run([sys.executable, script, root], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    # The motion database's mathematics reaching up into the store.
    (root / "database" / "isomap.cc").write_text('#include "database/pca.h"\n\n#include "store/store.h"\n')
    bad = subprocess.run([sys.executable, script, root], capture_output=True, text=True)
    assert bad.returncode == 1, bad.stdout
    assert "database/isomap.cc:3: includes store/" in bad.stdout, bad.stdout
    assert "1 includes break the module rule" in bad.stdout, bad.stdout
print("check-deps: a tree with an include from above is refused, one without passes")
