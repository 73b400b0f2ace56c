"""A navaid process for the kill -9 test: guidance → rolling-tip on PORT for SECONDS (realtime)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cane_guidance_plugins import build_pipeline  # noqa: E402

from navaid.scheduler import Runner  # noqa: E402

if __name__ == "__main__":
    port, seconds = sys.argv[1], float(sys.argv[2])
    print("RUNNING", flush=True)
    Runner(build_pipeline(port, frames=int(seconds * 30)), mode="realtime").run()
