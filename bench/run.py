"""`make bench`: run every benchmark at its default size; JSON lines on stdout."""

import subprocess
import sys

BENCHES = [["bench.build"], ["bench.mesh", "--count", "100", "--jobs", "2"], ["bench.animate"],
           ["bench.surface", "--count", "20"], ["bench.world", "--counts", "300", "1000"]]

for bench in BENCHES:
    subprocess.run([sys.executable, "-m", *bench], check=True)
